"""The runner: a scene and an output folder in; a finished, resumable run folder out.

The folder's files are listed in ``folder``.  A run killed at any moment and started again with
``resume=True`` reloads the checkpoint, drops the rows and frames written after it, and goes on:
its report and trajectory end up the same as an uninterrupted run's.

The runner lists the reporters of a run (:meth:`Run.reporters`): the report, the trajectory, the
moving wall, the permanent set where the scene has one, the checkpoint and the progress bar.
"""

from __future__ import annotations

import time
import warnings
from pathlib import Path

import openmm
from openmm import app

from ..model.forces import BuiltSystem, build_system
from ..model.scene import Scene, dump_scene, load_scene, replace
from .drivers import PermanentSetReporter, WallReporter
from .estimate import check_resources
from .folder import (
    REST_ANGLES_FILE,
    RUN_FILES,
    FolderRepaired,
    RunFolderError,
    atomic_write,
    comparable_scene,
    dcd_layout,
    truncate_dcd,
    truncate_report,
    write_description,
    write_status,
    write_topology,
)
from .integrity import read_report, read_run_scene, read_topology, resume_problems
from .ownership import FolderLock, check_folder, mark_folder
from .platform import get_platform, make_integrator, on_platform, set_initial_state
from .reporters import CheckpointReporter, CSVReporter, ProgressReporter
from .restart import StateCompanion, TimeLimitReached, TimeLimitReporter, restore
from .sampling import SimulationBlowup
from .signals import Interrupted, signals_as_interrupts

__all__ = ["Run", "RunArgumentError", "run_scene"]


#: The run of each walls.protocol other than "steady": run/protocols.py registers its subclasses here
#: (the run package imports it, so they are there whenever this module is).
PROTOCOL_RUNS: dict = {}


class RunArgumentError(ValueError):
    """An argument of a run that cannot be used (a step count that is not positive, an output
    path that is a file)."""


def _check_out(out) -> None:
    """Refuse an empty output path, and one that is a file or lies under one."""
    if str(out).strip() == "":
        raise RunArgumentError("the run folder is empty (--out ''); name a folder")
    out = Path(out)
    for path in (out, *out.parents):
        if path.exists():
            if not path.is_dir():
                what = "" if path == out else f" (it lies under {path})"
                raise RunArgumentError(
                    f"{path}: is a file, not a folder; the run folder {out} cannot be made{what}"
                )
            return


def _holds_run(out: Path) -> bool:
    """Whether ``out`` holds a run: its scene.toml and a checkpoint (a run stopped before its first
    checkpoint, during start-up, holds nothing a fresh start would lose)."""
    return (out / "scene.toml").exists() and (out / "checkpoint.chk").exists()


def _nothing_to_resume(out: Path) -> str:
    if (out / "scene.toml").exists():
        return (
            f"{out}: holds no checkpoint.chk: the run was stopped during its start-up, before its first "
            "checkpoint; there is nothing to resume: start it again into the same folder (no "
            "--overwrite needed)"
        )
    return f"{out}: holds no run to resume (no scene.toml and checkpoint.chk)"


def _check_steps(steps) -> None:
    if steps is not None and (isinstance(steps, bool) or int(steps) != steps or steps <= 0):
        raise RunArgumentError(f"steps must be a positive number of steps, got {steps}")


def _check_hours(max_hours) -> None:
    if max_hours is not None and not (isinstance(max_hours, (int, float)) and max_hours > 0):
        raise RunArgumentError(f"max_hours must be a positive number of hours, got {max_hours}")


class Run:
    """One run of a scene into an output folder.

    Parameters
    ----------
    scene : Scene or None
        The scene; None with ``resume`` (the folder's scene.toml is used).
    out : str or Path
        The run folder.
    resume : bool, default False
        Continue the run in ``out`` from its checkpoint.  A scene given with it must be the run's,
        except for walls.target (and where it runs): a finished compression goes on to the new
        target, and the folder's scene.toml says so.
    overwrite : bool, default False
        Replace a run that ``out`` already holds.
    steps : int, optional
        Run this many steps in all (overrides the scene's target).
    platform : str, optional
        OpenMM platform name (overrides run.platform).
    progress : bool, default True
        Show a progress bar.
    max_hours : float, optional
        Stop cleanly before this many hours (a batch job's limit), counted from now: at the
        first report step past it the run checkpoints, records ``interrupted`` in status.json and
        :meth:`run` raises :class:`~.restart.TimeLimitReached`; resume it to go on.  The overshoot is
        at most one report interval.
    allow_huge : bool, default False
        Run even with more than 1e12 steps, or a shell larger than this machine's available memory
        (:func:`~.estimate.check_resources`).

    Raises
    ------
    RunFolderError
        If ``out`` holds no run to resume, a resume is given a different scene, or ``out`` holds a run
        and neither ``resume`` nor ``overwrite`` is given.
    RunArgumentError
        On an unusable ``out``, ``steps`` or ``max_hours``.
    ResourceError
        On a run that drives the wall past L = 0, or (without ``allow_huge``) one of more than 1e12 steps
        or too large for this machine's memory.
    ValueError
        If no scene is given without ``resume``.

    Subclasses (a release) change what is built and how a fresh run starts through the hooks
    ``_build``, ``_fresh``, ``_report``, ``_postfix`` and :meth:`reporters`, and the class
    attributes below.
    """

    #: the files a fresh run replaces
    files = RUN_FILES
    #: write a row at the first step (before any dynamics) and at the last, if it is no report step
    report_at_start = False
    report_at_end = False
    #: how to resume, in status.json's message when a run stops early
    resume_hint = "omm-coreshell run --out {out} --resume (Python: Run(None, out, resume=True).run())"

    def __new__(cls, *args, **kwargs):
        """A run of the scene's walls.protocol: :class:`Run` itself for 'steady', the protocol's
        subclass (:data:`PROTOCOL_RUNS`, run/protocols.py) for 'quasistatic' and 'adaptive'; a resume
        without a scene reads it from the folder's scene.toml (errors are left to ``__init__``)."""
        if cls is not Run:
            return super().__new__(cls)
        scene = args[0] if args else kwargs.get("scene")
        out = args[1] if len(args) > 1 else kwargs.get("out", ".")
        if scene is None and kwargs.get("resume"):
            try:
                scene = load_scene(Path(out) / "scene.toml")
            except Exception:
                scene = None
        mode = "steady" if scene is None or scene.walls is None else scene.walls.mode
        if mode == "steady":
            return super().__new__(cls)
        return super().__new__(PROTOCOL_RUNS[mode])

    def __init__(
        self,
        scene: Scene | None,
        out: str | Path,
        *,
        resume: bool = False,
        overwrite: bool = False,
        steps: int | None = None,
        platform: str | None = None,
        progress: bool = True,
        max_hours: float | None = None,
        allow_huge: bool = False,
    ):
        _check_out(out)
        self.out = check_folder(out, overwrite)
        self.overwrite = overwrite
        _check_steps(steps)
        _check_hours(max_hours)
        holds_run = _holds_run(self.out)
        deeper = None  # with resume: the run's scene with a new walls.target (the only physics it may change)
        if resume:
            if not holds_run:
                raise RunFolderError(_nothing_to_resume(self.out))
            saved = read_run_scene(self.out)
            if scene is not None and _physics(scene) != _physics(saved):
                if _physics(_target_of(scene, saved)) != _physics(saved):
                    raise RunFolderError(
                        f"{self.out}: the scene given differs from the one this run was started "
                        "with (scene.toml) in more than walls.target; resume without a scene or "
                        "with the same one (a new walls.target continues the compression)"
                    )
                deeper = replace(saved, **{"walls.target": scene.walls.target})
                _check_beyond(self.out, deeper)
            if scene is not None and platform is None and scene.run.platform != saved.run.platform:
                platform = scene.run.platform  # the scene given asks for its own platform
            scene = saved if deeper is None else deeper
        elif holds_run and not overwrite:
            raise RunFolderError(
                f"{self.out}: already holds a run (scene.toml); use resume to continue it "
                "or overwrite to replace it"
            )
        if scene is None:
            raise ValueError("a scene is required unless resuming")
        scene = on_platform(scene, platform)
        total = steps if steps is not None else scene.n_steps
        check_resources(scene, total, allow_huge)
        if deeper is not None:  # the folder's scene is the one that runs from here on
            atomic_write(self.out / "scene.toml", dump_scene(deeper))
        self._setup(scene, resume, progress, first_step=0, total_steps=total)
        self.set_time_limit(max_hours)

    def _setup(self, scene: Scene, resume: bool, progress: bool, first_step: int, total_steps: int) -> None:
        """The state every run starts with (a release's ``__init__`` calls this too)."""
        self.scene = scene
        self.resume = resume
        self.progress = progress
        self.first_step = first_step
        self.total_steps = total_steps
        self.initial_rest_angles = None  # a release of a permanent_set shell starts from set rest angles
        self.built: BuiltSystem | None = None
        self.simulation: app.Simulation | None = None
        self.plastic: PermanentSetReporter | None = None
        self.restored = None  # a resume's restart.Restored: from the checkpoint or state.xml
        self._resumed = None  # a resume from state.xml, for status.json
        self._platform_moved = False  # scene.toml to be rewritten with the next checkpoint
        self.max_hours = self.deadline = None  # set_time_limit sets them

    def set_time_limit(self, max_hours: float | None) -> None:
        """Stop cleanly ``max_hours`` from now (None: no limit); see the class docstring.

        Parameters
        ----------
        max_hours : float or None
            Hours from now; None for no limit.

        Raises
        ------
        RunArgumentError
            If ``max_hours`` is not a positive number.
        """
        _check_hours(max_hours)
        self.max_hours = max_hours
        self.deadline = None if max_hours is None else time.time() + 3600.0 * max_hours

    # Hooks ---------------------------------------------------------------------------------
    def _build(self) -> BuiltSystem:
        return build_system(self.scene)

    def _fresh(self, sim: app.Simulation) -> None:
        """Write the run's description and set the initial state."""
        scene, built = self.scene, self.built
        write_description(self.out, scene, built.system, built.topology, built.positions)
        set_initial_state(sim.context, built)

    def _report(self, append: bool) -> CSVReporter:
        return CSVReporter(self.out / "report.csv", self.built, self.scene.run.report_interval, append=append)

    def _postfix(self, state) -> str:
        w = self.scene.walls
        if w is None or w.v == 0:
            return ""
        return f"L/L0={self.scene.L_over_L0(state.getTime()._value):.4f}"

    # The run -------------------------------------------------------------------------------
    def _frames_due(self, step: int) -> int:
        """Trajectory frames a run from first_step holds at ``step`` (OpenMM writes one at every
        multiple of the interval)."""
        k = self.scene.run.trajectory_interval
        return step // k - self.first_step // k

    def _rows_due(self, step: int) -> list[int]:
        """The steps of the rows a run from first_step holds at ``step``."""
        k = self.scene.run.report_interval
        rows = [self.first_step] if self.report_at_start else []
        rows += range((self.first_step // k + 1) * k, step + 1, k)
        if self.report_at_end and step == self.total_steps and step % k:
            rows.append(step)
        return rows

    def _start(self) -> None:
        scene, out = self.scene, self.out
        check_folder(out, overwrite=getattr(self, "overwrite", True))  # again, under run()'s lock
        mark_folder(out)
        if not self.resume and _holds_run(out) and not getattr(self, "overwrite", True):
            raise RunFolderError(f"{out}: already holds a run (another process finished one there)")
        self.built = built = self._build()
        platform, props = get_platform(scene.run.platform, scene.run.precision, scene.run.threads)
        sim = app.Simulation(built.topology, built.system, make_integrator(scene), platform, props)
        self.simulation = sim
        if self.resume:
            self._restore(sim)
            step = sim.currentStep
            problems = resume_problems(
                out, step, self._rows_due(step), self._frames_due(step), built.system.getNumParticles()
            )
            if problems:
                raise RunFolderError(
                    f"{out}: cannot resume from the checkpoint at step {step} without a gap: "
                    + "; ".join(problems)
                    + ". Nothing was changed; start the run again with --overwrite (Python: overwrite=True)"
                )
            try:
                read_topology(out)
            except RunFolderError as exc:  # not read by the run itself, but by everything after it
                write_topology(out, built.topology, built.positions)
                warnings.warn(
                    f"{exc}; topology.pdb was written again from scene.toml", FolderRepaired, stacklevel=2
                )
            truncate_report(out / "report.csv", sim.currentStep)
            append_dcd = truncate_dcd(out / "trajectory.dcd", self._frames_due(sim.currentStep)) > 0
        else:
            for name in self.files:
                (out / name).unlink(missing_ok=True)
            self._fresh(sim)
            append_dcd = False
        r = scene.run
        self.report = self._report(append=self.resume)
        self.checkpointer = CheckpointReporter(
            out / "checkpoint.chk",
            r.checkpoint_interval,
            on_save=self._checkpointed,
            companions=[StateCompanion(sim.context)],
            guard=self.report.guard,
        )
        self.bar = ProgressReporter(
            self.total_steps, r.report_interval, sim.currentStep, self.progress, self._postfix
        )
        sim.reporters = self.reporters(append_dcd)
        if not self.resume:
            if self.report_at_start:
                self._report_now()
            self.checkpointer.save(sim.context)

    def _restore(self, sim: app.Simulation) -> None:
        """Restore a resumed run: its checkpoint, or on another platform or machine its state.xml
        (restart.restore), recording the change in status.json (``resumes``) and, with the first
        checkpoint made on the new platform, in scene.toml (run.platform: the checkpoint's)."""
        out, now = self.out, self.scene.run
        ran = load_scene(out / "scene.toml").run
        switched = (ran.platform, ran.precision) != (now.platform, now.precision)
        try:
            self.restored = restore(sim.context, out, ran.platform, now.platform, switched)
        except FileNotFoundError as exc:
            raise RunFolderError(str(exc)) from None
        if self.restored.source == "checkpoint":
            return
        # scene.toml names the platform of the checkpoint: rewritten with the first one made here
        self._platform_moved = switched
        self._resumed = {
            "step": self.restored.step,
            "from": ran.platform,
            "to": now.platform,
            "source": self.restored.source,
            "reason": self.restored.reason,
        }

    def reporters(self, append_dcd: bool) -> list:
        """The run's reporters, in the order they act at a step where several are due.

        The report and frames read the state the last chunk ran with; the wall then moves for the
        next chunk (:class:`WallReporter`), the rest angles of a permanent_set shell are set
        (:class:`PermanentSetReporter`, a companion of the checkpoint: its rest angles are saved
        beside each checkpoint and loaded on resume), and the checkpoint holds the moved wall.
        With a time limit, a reporter that stops the run at the first report step past it comes last.

        Parameters
        ----------
        append_dcd : bool
            Continue trajectory.dcd (a resume) instead of starting it anew.

        Returns
        -------
        list
            The report, the DCDReporter, the wall driver (a moving wall), the permanent set (a
            permanent_set shell), the checkpointer and the progress bar, then the time limit if any.
        """
        sim, built, scene, out = self.simulation, self.built, self.scene, self.out
        listed = [
            self.report,
            app.DCDReporter(str(out / "trajectory.dcd"), scene.run.trajectory_interval, append=append_dcd),
        ]
        if "wall_moving" in built.groups and scene.walls.v != 0:
            self.driver = WallReporter.for_scene(built)
            if sim.currentStep % self.driver.interval == 0:
                self.driver.apply(sim.context, sim.integrator.getStepSize(), sim.context.getState().getTime())
            listed.append(self.driver)
        if scene.shell.plasticity == "permanent_set":
            self.plastic = PermanentSetReporter(built)
            if self.resume:
                self.plastic.load_beside(self.checkpointer.path, sim.context)
            else:
                (out / REST_ANGLES_FILE).unlink(missing_ok=True)
                if self.initial_rest_angles is not None:
                    self.plastic.set_rest_angles(sim.context, self.initial_rest_angles)
            self.checkpointer.companions.append(self.plastic)
            listed.append(self.plastic)
        listed = [*listed, self.checkpointer, self.bar]
        if self.deadline is not None:
            listed.append(TimeLimitReporter(self.deadline, scene.run.report_interval, self.max_hours))
        return listed

    def _checkpointed(self, step: int) -> None:
        """status.json while running: the step a resume would start from."""
        if self._platform_moved:
            (self.out / "scene.toml").write_text(dump_scene(self.scene))
            self._platform_moved = False
        write_status(self.out, "running", step, self._checkpoint_message(step))

    def _checkpoint_message(self, step: int) -> str:
        return f"last checkpoint at step {step} of {self.total_steps}"

    def _report_now(self) -> None:
        self.report.report(
            self.simulation,
            self.simulation.context.getState(
                getPositions=True, getVelocities=self.report.velocities, getEnergy=True
            ),
        )

    def run(self) -> Path:
        """Run to the end; return the run folder.

        status.json says "running", then "finished", "interrupted" or "failed".

        Returns
        -------
        Path
            The run folder.

        Raises
        ------
        SimulationBlowup
            With the last good checkpoint kept (an OpenMM error during the steps is raised as one too).
        KeyboardInterrupt
            After saving a checkpoint (when every row and frame due is on disk).
        TimeLimitReached
            When ``max_hours`` ran out, after checkpointing.
        """
        with signals_as_interrupts(), FolderLock(self.out):
            return self._run()

    def _run(self) -> Path:
        self._start()
        sim = self.simulation
        if self._resumed is not None:
            write_status(self.out, "running", sim.currentStep, self.restored.note, resumed=self._resumed)
        else:
            write_status(self.out, "running", sim.currentStep)
        try:
            self._advance()
            self.report.guard(sim.context)  # the last state, checkpointed below, is checked too
        except KeyboardInterrupt as exc:  # Ctrl-C, SIGTERM or SIGHUP (run/signals.py)
            self._interrupted(str(exc) if isinstance(exc, Interrupted) else "stopped by SIGINT")
            raise
        except TimeLimitReached as exc:
            message = self._interrupted(f"the time limit of {self.max_hours:g} h was reached")
            raise TimeLimitReached(exc.step, self.max_hours, message) from None
        except SimulationBlowup as exc:
            write_status(self.out, "failed", exc.step, str(exc) + " (the last good checkpoint is kept)")
            raise
        except openmm.OpenMMException as exc:
            step = sim.currentStep
            blowup = SimulationBlowup(
                step,
                step * self.scene.dynamics.dt,
                "the integrator",
                f"{str(exc).splitlines()[0]}; the time step dt = {self.scene.dynamics.dt:g} "
                "is likely too large, or beads overlap",
            )
            write_status(self.out, "failed", step, str(blowup) + " (the last good checkpoint is kept)")
            raise blowup from exc
        finally:
            self._close()
        self.checkpointer.save(sim.context)
        write_status(self.out, "finished", sim.currentStep)
        return self.out

    def _advance(self) -> None:
        """Take the run from where it stands to its end (a protocol's run says how)."""
        sim = self.simulation
        remaining = self.total_steps - sim.currentStep
        if remaining > 0:
            sim.step(remaining)
            if self.report_at_end and sim.currentStep % self.report.interval:
                self._report_now()

    def _interrupted(self, why: str = "") -> str:
        """Checkpoint where the run stopped, if every row and frame due by then is on disk
        (a Ctrl-C can land between two reporters); otherwise keep the last checkpoint.  Records
        ``interrupted`` in status.json with ``why`` and how to resume; returns that message."""
        sim, r = self.simulation, self.scene.run
        step = sim.currentStep
        rows = truncate_report(self.out / "report.csv", step)
        layout = dcd_layout(self.out / "trajectory.dcd")
        frames = 0 if layout is None else layout["n_frames"]
        rows_due = step // r.report_interval - self.first_step // r.report_interval + self.report_at_start
        resume = self.resume_hint.format(out=self.out)
        if rows == rows_due and frames == self._frames_due(step):
            self.checkpointer.save(sim.context)
            message = f"checkpoint at step {step}; resume with {resume}"
        else:
            message = f"the last periodic checkpoint is kept; resume with {resume}"
        if why:
            message = f"{why}; {message}"
        write_status(self.out, "interrupted", step, message)
        return message

    def _close(self) -> None:
        for reporter in self.simulation.reporters:
            close = getattr(reporter, "close", None)
            if close is not None:
                close()
        # OpenMM's DCDReporter closes its file only in __del__.
        for reporter in self.simulation.reporters:
            if isinstance(reporter, app.DCDReporter):
                reporter._out.close()


def _check_beyond(out: Path, scene: Scene) -> None:
    """Refuse a new walls.target the run in ``out`` has already passed (its last row's L/L0): the run
    would stop at once, and its scene.toml would name a target it never stopped at."""
    rows = read_report(out)["L_over_L0"] if (out / "report.csv").exists() else ()
    if len(rows) == 0:
        return
    reached, target = float(rows.iloc[-1]), scene.walls.target
    if (target - reached) * scene.walls.v <= 0:  # (v < 0: the target must lie below reached)
        raise RunFolderError(
            f"{out}: walls.target = {target:g} is not beyond L/L0 = {reached:.6g}, where the run is; "
            "a resume with a new target continues the compression past where it is"
        )


def _target_of(scene: Scene, saved: Scene) -> Scene:
    """``scene`` with ``saved``'s walls.target (both with walls), or ``scene`` itself."""
    if scene.walls is None or saved.walls is None:
        return scene
    return replace(scene, **{"walls.target": saved.walls.target})


def _physics(scene: Scene) -> dict:
    """The scene less what a resume may change: run.steps and where it runs (platform, precision,
    threads)."""
    d = comparable_scene(scene)
    for key in ("platform", "precision", "threads"):
        d.get("run", {}).pop(key, None)
    return d


def run_scene(scene: Scene | str | Path, out: str | Path, **kwargs) -> Path:
    """Run a scene (object or file) into ``out``; see :class:`Run` for the options.

    Parameters
    ----------
    scene : Scene, str or Path
        The scene, or the path of a scene file.
    out : str or Path
        The run folder.
    **kwargs
        The options of :class:`Run`.

    Returns
    -------
    Path
        The run folder.
    """
    if isinstance(scene, (str, Path)):
        scene = load_scene(scene)
    return Run(scene, out, **kwargs).run()
