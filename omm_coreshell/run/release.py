"""Release runs: compress, remove the moving wall at once, watch the shell recoil and relax.

A release starts from a state of a compression run (docs/model.md, experiment 4):

- from a **run folder** at a chosen L/L0: the nearest saved state, which is
  either the folder's checkpoint (positions and velocities, exact) or a frame
  of ``trajectory.dcd`` (positions only, in single precision; the velocities
  are then drawn at the scene's temperature).  Ties go to the checkpoint.
  What was used is stated (:meth:`ReleaseStart.describe`, ``release.toml``).
  With ``plasticity = "permanent_set"`` only the checkpoint carries the set
  rest angles, so only the checkpoint is used; the error then says to run
  the compression with ``walls.target`` at the release point;
- from a **scene file with a** ``[release]`` **table** (keys ``at``: L/L0 of
  the release, default ``walls.target``; ``time``: how long to follow the
  release, tau): the compression runs to ``walls.target = at`` into
  ``OUT/compression``, and the release from its final checkpoint into
  ``OUT/release``.

**decision**: the moving wall is removed from the System
(``System.removeForce`` of the force named ``wall_moving``), not parked far
away: both walls share ``wall_eps`` and ``wall_sigma``, so switching it off
through a parameter would switch off the fixed wall too, and a parked wall
would still cost a force evaluation.  The release System is the compression
System less that force; everything else (fixed wall, core, clamp, thermostat)
is unchanged.  The dynamics go on with the scene's integrator
(LangevinMiddle at its temperature and friction, a fresh random stream from
``dynamics.seed``), the step count and the time carrying on from the
compression's.

A release folder holds what a run folder holds (``scene.toml``,
``system.xml`` of the release System, ``topology.pdb`` at the release,
``report.csv``, ``trajectory.dcd``, ``checkpoint.chk``, ``status.json``) and
``release.toml`` (where the start came from).  report.csv has the columns of
a compression run (:data:`omm_coreshell.run.reporters.COLUMNS`; ``L`` and
``L_over_L0`` hold their values at the release, the wall being gone;
``F_wall`` is 0) and three more: ``t_release`` (tau since the release),
``z_free`` (sigma, mean z of the top ring, the free end) and ``v_recoil``
(sigma/tau, mean z velocity of the top ring: positive when the free end moves
away from the fixed wall).  The first row is the state at the release, the last the state at
its end (whether or not a report step).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import openmm

from ..model.forces import BuiltSystem, build_system
from ..model.scene import Scene, SceneError, load_scene, parse_toml, replace, toml_value
from .folder import (
    RELEASE_FILE,
    REST_ANGLES_FILE,
    RUN_FILES,
    RunFolderError,
    comparable_scene,
    dcd_layout,
    frame_step,
    load_rest_angles,
    read_status,
    run_first_step,
    write_description,
)
from .platform import get_platform, kelvin, make_integrator, on_platform
from .reporters import COLUMNS, CSVReporter
from .restart import STATE_FILE, load_state
from .runner import Run

__all__ = [
    "ReleaseError",
    "ReleaseStart",
    "ReleaseRun",
    "build_release_system",
    "reached_range",
    "find_start",
    "release_run",
    "release_scene",
    "load_release_scene",
    "RELEASE_COLUMNS",
    "RELEASE_FILE",
    "read_release",
]

#: How far outside the reached L/L0 range a request may lie and still count as reached.
AT_TOLERANCE = 1e-6


class ReleaseError(ValueError):
    """A release cannot start as asked (an L/L0 never reached, no moving wall, no saved state)."""


# --------------------------------------------------------------------------------------------
# The release System
def build_release_system(scene: Scene) -> BuiltSystem:
    """The compression System of ``scene`` less its moving wall (the force named ``wall_moving``).

    Parameters
    ----------
    scene : Scene
        The compression's scene; it must have walls.

    Returns
    -------
    BuiltSystem
        The force removed from ``system`` and ``groups`` less ``"wall_moving"``; everything else is
        :func:`build_system`'s.

    Raises
    ------
    ReleaseError
        If the scene has no [walls].
    """
    if scene.walls is None:
        raise ReleaseError("the scene has no [walls]: there is no moving wall to remove")
    built = build_system(scene)
    index = [i for i, f in enumerate(built.system.getForces()) if f.getName() == "wall_moving"]
    built.system.removeForce(index[0])
    built.groups.pop("wall_moving")
    return built


# --------------------------------------------------------------------------------------------
# Where to start
@dataclass
class ReleaseStart:
    """The state a release starts from.

    Parameters
    ----------
    kind : str
        "checkpoint" or "frame".
    step : int
        Step of the source state.
    time : float
        Time of the source state, in tau.
    L_over_L0 : float
        L/L0 of the source state (L = L0 + v t).
    positions : ndarray, shape (n_beads, 3)
        Bead positions in sigma.
    velocities : ndarray, shape (n_beads, 3), optional
        Bead velocities in sigma/tau, or None (drawn at the scene's temperature).
    rest_angles : ndarray, shape (n_angles,), optional
        The set rest angles in radians for a permanent_set shell, else None.
    frame : int, optional
        DCD frame index (kind "frame").
    requested : float, optional
        The L/L0 asked for.
    source : str, default ""
        The run folder the state comes from.
    notes : list of str, default []
        Remarks added to :meth:`describe` (e.g. an unreadable checkpoint, a reused compression).
    """

    kind: str
    step: int
    time: float
    L_over_L0: float
    positions: np.ndarray
    velocities: np.ndarray | None = None
    rest_angles: np.ndarray | None = None
    frame: int | None = None
    requested: float | None = None
    source: str = ""
    notes: list = field(default_factory=list)

    def describe(self) -> str:
        """Say where the release starts from, in one line (written to release.toml).

        Returns
        -------
        str
            The source, step, time, L/L0 (and the one asked for), the velocities used, then the notes,
            joined by "; ".
        """
        what = "the checkpoint" if self.kind == "checkpoint" else f"trajectory frame {self.frame}"
        vel = (
            "its velocities" if self.velocities is not None else "velocities drawn at the scene's temperature"
        )
        asked = f" (asked for {self.requested:.6g})" if self.requested is not None else ""
        text = (
            f"released from {what} of {self.source} at step {self.step}, t = {self.time:.6g} tau, "
            f"L/L0 = {self.L_over_L0:.6g}{asked}, with {vel}"
        )
        return "; ".join([text, *self.notes])


def _L_over_L0(scene: Scene, step: int) -> float:
    return scene.L_over_L0(step * scene.dynamics.dt)


def _frame_steps(run_dir: Path, scene: Scene) -> list[int]:
    """The steps of the frames on disk in the run folder's trajectory.dcd, derived from their
    index, run.trajectory_interval and the run's first step (folder.frame_step), not from the DCD
    header, which OpenMM rewrites once a run passes 2^31 steps."""
    layout = dcd_layout(run_dir / "trajectory.dcd")
    n = 0 if layout is None else layout["n_frames"]
    first, interval = run_first_step(run_dir), scene.run.trajectory_interval
    return [frame_step(k, interval, first) for k in range(n)]


def _report_steps(path: Path) -> np.ndarray:
    if not path.exists():
        return np.zeros(0, dtype=int)
    steps = []
    with open(path) as fh:
        next(fh, None)
        for line in fh:
            if line.endswith("\n") and line.strip():
                steps.append(int(line.split(",", 1)[0]))
    return np.asarray(steps, dtype=int)


def _checkpoint_state(run_dir: Path, scene: Scene):
    """(step, time, positions, velocities) of the run's checkpoint, loaded on the run's platform."""
    built = build_system(scene)
    r = scene.run
    platform, props = get_platform(r.platform, r.precision, r.threads)
    context = openmm.Context(built.system, make_integrator(scene), platform, props)
    with open(run_dir / "checkpoint.chk", "rb") as fh:
        context.loadCheckpoint(fh.read())
    st = context.getState(getPositions=True, getVelocities=True)
    return (
        context.getStepCount(),
        st.getTime()._value,
        st.getPositions(asNumpy=True)._value.copy(),
        st.getVelocities(asNumpy=True)._value.copy(),
    )


def reached_range(run_dir: str | Path, checkpoint_step: int | None = None) -> tuple[float, float, int]:
    """(lowest, highest) L/L0 a compression run has reached, and its last step on disk.

    The last step is the largest step of report.csv, trajectory.dcd and ``checkpoint_step`` (the final
    checkpoint of a run lies at its last step, which need not be a report step).

    Parameters
    ----------
    run_dir : str or Path
        The compression's run folder.
    checkpoint_step : int, optional
        The step of its checkpoint, when known.

    Returns
    -------
    lowest : float
        The lower of 1 and L/L0 at the last step.
    highest : float
        The higher of the two.
    last_step : int
        The last step on disk (0 when there is none).
    """
    run_dir = Path(run_dir)
    scene = load_scene(run_dir / "scene.toml")
    steps = _report_steps(run_dir / "report.csv")
    frames = _frame_steps(run_dir, scene)
    last = max(
        [
            0,
            *steps.tolist(),
            *frames[-1:],
            *([checkpoint_step] if checkpoint_step is not None else []),
        ]
    )
    ends = (1.0, _L_over_L0(scene, last))
    return min(ends), max(ends), last


def find_start(run_dir: str | Path, at: float, *, prefer: str = "nearest") -> ReleaseStart:
    """The saved state of a compression run nearest to L/L0 = ``at``.

    The checkpoint is loaded on the run's platform; when it cannot be read there, frames only are
    considered (and the start's notes say so).  A permanent_set shell uses the checkpoint only, with its
    stored rest angles, and only within 1e-3 of ``at``.

    Parameters
    ----------
    run_dir : str or Path
        The compression's run folder.
    at : float
        The L/L0 of the release.
    prefer : str, default "nearest"
        "nearest" (checkpoint or frame, ties to the checkpoint) or "checkpoint".

    Returns
    -------
    ReleaseStart
        The state, with its source and what was asked for.

    Raises
    ------
    ReleaseError
        When ``at`` lies outside the L/L0 range the run reached (naming that range), when the folder is
        no run folder or its walls do not move, holds no readable state, or a permanent_set shell's
        checkpoint is not at ``at``.
    """
    run_dir = Path(run_dir)
    if not (run_dir / "scene.toml").exists():
        raise ReleaseError(f"{run_dir}: not a run folder (no scene.toml)")
    scene = load_scene(run_dir / "scene.toml")
    if scene.walls is None or scene.walls.v == 0:
        raise ReleaseError(f"{run_dir}: the run's walls do not move; there is no compression to release")
    at = float(at)
    permanent = scene.shell.plasticity == "permanent_set"
    candidates = []  # (distance, order, kind, step, frame)
    notes = []
    ck_state = None
    if (run_dir / "checkpoint.chk").exists():
        try:
            ck_state = _checkpoint_state(run_dir, scene)
            candidates.append((abs(_L_over_L0(scene, ck_state[0]) - at), 0, "checkpoint", ck_state[0], None))
        except (openmm.OpenMMException, RuntimeError) as exc:
            why = (
                f"the checkpoint could not be read on the {scene.run.platform} platform here "
                f"({str(exc).splitlines()[0]})"
            )
            if (run_dir / STATE_FILE).exists():  # the same step's state, portable
                st = load_state(run_dir / STATE_FILE)
                ck_state = (
                    int(st.getStepCount()),
                    st.getTime()._value,
                    st.getPositions(asNumpy=True)._value.copy(),
                    st.getVelocities(asNumpy=True)._value.copy(),
                )
                candidates.append(
                    (abs(_L_over_L0(scene, ck_state[0]) - at), 0, "checkpoint", ck_state[0], None)
                )
                notes.append(f"{why}, so its {STATE_FILE} (the same step, portable) was used")
            else:
                notes.append(f"{why}, so frames only were considered")
    lo, hi, last = reached_range(run_dir, None if ck_state is None else ck_state[0])
    if not (lo - AT_TOLERANCE <= at <= hi + AT_TOLERANCE):
        raise ReleaseError(
            f"{run_dir}: the run never reached L/L0 = {at:g}: it went from L/L0 = 1 to "
            f"{_L_over_L0(scene, last):.6g} (step {last}); release within [{lo:.6g}, {hi:.6g}], "
            "or continue the run further (omm-coreshell run --resume --steps N)"
        )
    if not permanent and prefer == "nearest":
        for k, step in enumerate(_frame_steps(run_dir, scene)):
            candidates.append((abs(_L_over_L0(scene, step) - at), 1, "frame", step, k))
    if not candidates:
        raise ReleaseError(
            f"{run_dir}: holds no readable checkpoint" + ("" if permanent else " and no frames")
        )
    _, _, kind, step, frame = min(candidates)
    L = _L_over_L0(scene, step)
    if permanent and abs(L - at) > 1e-3:
        raise ReleaseError(
            f"{run_dir}: a permanent_set shell can be released only from its checkpoint (the "
            f"frames do not hold the set rest angles), which is at L/L0 = {L:.6g}, not {at:g}; "
            f"run the compression with walls.target = {at:g}"
        )
    rest = None
    if kind == "checkpoint":
        step, time, x, v = ck_state
        if permanent:
            rest = load_rest_angles(run_dir / REST_ANGLES_FILE, step)
    else:
        import mdtraj as md

        traj = md.load_frame(str(run_dir / "trajectory.dcd"), frame, top=str(run_dir / "topology.pdb"))
        x, v, time = traj.xyz[0].astype(float), None, step * scene.dynamics.dt
    return ReleaseStart(
        kind=kind,
        step=int(step),
        time=float(time),
        L_over_L0=L,
        positions=x,
        velocities=v,
        rest_angles=rest,
        frame=frame,
        requested=at,
        source=str(run_dir),
        notes=notes,
    )


# --------------------------------------------------------------------------------------------
# Reporting
def _release_L(s, b) -> float:
    return b.release_L


def _top(b) -> np.ndarray:
    return b.lattice.end_rings[1]


#: report.csv of a release: the compression columns (L and L_over_L0 frozen at the release), then
#: t_release (tau), z_free (sigma), v_recoil (sigma/tau).
RELEASE_COLUMNS = [
    *[
        (
            name,
            unit,
            {"L": _release_L, "L_over_L0": lambda s, b: b.release_L / b.scene.shell.length}.get(name, get),
        )
        for name, unit, get in COLUMNS
    ],
    ("t_release", "tau", lambda s, b: s.time - b.release_time),
    ("z_free", "sigma", lambda s, b: float(s.positions[_top(b), 2].mean())),
    ("v_recoil", "sigma/tau", lambda s, b: float(s.velocities[_top(b), 2].mean())),
]
RELEASE_COLUMN_NAMES = [c[0] for c in RELEASE_COLUMNS]


# --------------------------------------------------------------------------------------------
# The run
def _write_release_toml(out: Path, table: dict) -> None:
    lines = ["# Where this release started from (omm_coreshell.run.release). Reduced LJ units.", "[release]"]
    for key, value in table.items():
        if value is None:
            continue
        if isinstance(value, (np.integer,)):
            value = int(value)
        if isinstance(value, (np.floating,)):
            value = float(value)
        lines.append(f"{key} = {toml_value(value)}")
    (out / RELEASE_FILE).write_text("\n".join(lines) + "\n")


def read_release(out: str | Path) -> dict:
    """The [release] table of a release folder's release.toml.

    Parameters
    ----------
    out : str or Path
        The release folder.

    Returns
    -------
    dict
        source, kind, frame, step, time (tau), L_over_L0, requested, duration (tau), velocities, wall and
        description (the keys whose value was None are absent).
    """
    return parse_toml((Path(out) / RELEASE_FILE).read_text())["release"]


class ReleaseRun(Run):
    """Follow a release for ``time`` tau into the folder ``out``.

    A :class:`~omm_coreshell.run.runner.Run` of the release System from the start's state, with the
    release's columns (:data:`RELEASE_COLUMNS`), a row at the release and one at its end.

    Parameters
    ----------
    scene : Scene or None
        The compression's Scene (the release System is built from it); with ``resume`` the folder's
        scene.toml is used instead.
    start : ReleaseStart or None
        The state to start from; None with ``resume``.
    out : str or Path
        The release folder.
    time : float, optional
        tau to follow after the release (with resume: taken from release.toml).
    resume, overwrite, platform, progress
        As for :class:`omm_coreshell.run.runner.Run`.
    report_interval, trajectory_interval : int, optional
        Override the scene's, in steps (a release often wants finer rows).

    Raises
    ------
    RunFolderError
        If ``out`` holds no release to resume, or holds a run and ``overwrite`` is False.
    ValueError
        If scene, start or time is missing without ``resume``.
    ReleaseError
        If ``time`` is not positive.
    """

    files = (*RUN_FILES, RELEASE_FILE)
    report_at_start = True
    report_at_end = True
    resume_hint = "omm-coreshell release SOURCE --out {out} --resume"

    def __init__(
        self,
        scene: Scene | None,
        start: ReleaseStart | None,
        out,
        time: float | None = None,
        *,
        resume: bool = False,
        overwrite: bool = False,
        platform: str | None = None,
        progress: bool = True,
        report_interval: int | None = None,
        trajectory_interval: int | None = None,
    ):
        self.out = Path(out)
        holds = (self.out / RELEASE_FILE).exists() or (self.out / "scene.toml").exists()
        if resume:
            if not (self.out / RELEASE_FILE).exists() or not (self.out / "checkpoint.chk").exists():
                raise RunFolderError(
                    f"{self.out}: holds no release to resume (no release.toml and checkpoint.chk)"
                )
            meta = read_release(self.out)
            scene = load_scene(self.out / "scene.toml")
            self.release_step, self.release_time = int(meta["step"]), float(meta["time"])
            self.release_L = float(meta["L_over_L0"]) * scene.shell.length
            self.duration = float(meta["duration"])
        else:
            if holds and not overwrite:
                raise RunFolderError(f"{self.out}: already holds a run; use overwrite to replace it")
            if scene is None or start is None or time is None:
                raise ValueError("a scene, a start and a time are required unless resuming")
            if not time > 0:
                raise ReleaseError(f"the release time must be positive, got {time}")
            self.release_step, self.release_time = start.step, start.time
            self.release_L = start.L_over_L0 * scene.shell.length
            self.duration = float(time)
        n_steps = int(math.ceil(self.duration / scene.dynamics.dt - 1e-9))
        changes = {"run.steps": self.release_step + n_steps}
        if report_interval is not None:
            changes["run.report_interval"] = int(report_interval)
        if trajectory_interval is not None:
            changes["run.trajectory_interval"] = int(trajectory_interval)
        self.start = start
        self._setup(
            on_platform(replace(scene, **changes), platform),
            resume,
            progress,
            first_step=self.release_step,
            total_steps=self.release_step + n_steps,
        )
        self.final_step = self.total_steps
        self.initial_rest_angles = None if start is None else start.rest_angles

    def _build(self) -> BuiltSystem:
        built = build_release_system(self.scene)
        built.release_L, built.release_time = self.release_L, self.release_time
        return built

    def _fresh(self, sim) -> None:
        scene, out, built, st = self.scene, self.out, self.built, self.start
        write_description(out, scene, built.system, built.topology, st.positions)
        _write_release_toml(
            out,
            {
                "source": st.source,
                "kind": st.kind,
                "frame": st.frame,
                "step": st.step,
                "time": st.time,
                "L_over_L0": st.L_over_L0,
                "requested": st.requested,
                "duration": self.duration,
                "velocities": "from the checkpoint"
                if st.velocities is not None
                else "drawn at the temperature",
                "wall": "moving wall removed from the System (force 'wall_moving')",
                "description": st.describe(),
            },
        )
        sim.context.setPositions(st.positions)
        sim.context.setTime(st.time)
        sim.currentStep = st.step
        if st.velocities is not None:
            sim.context.setVelocities(st.velocities)
        elif scene.dynamics.temperature > 0:
            sim.context.setVelocitiesToTemperature(kelvin(scene.dynamics.temperature), scene.dynamics.seed)

    def _report(self, append: bool) -> CSVReporter:
        return CSVReporter(
            self.out / "report.csv",
            self.built,
            self.scene.run.report_interval,
            append=append,
            columns=RELEASE_COLUMNS,
            velocities=True,
        )

    def _postfix(self, state) -> str:
        return f"t_release={state.getTime()._value - self.release_time:.4g}"


def release_run(run_dir, at: float, time: float, out, **kwargs) -> tuple[Path, ReleaseStart]:
    """Release the compression run in ``run_dir`` at L/L0 = ``at`` for ``time`` tau into ``out``.

    Parameters
    ----------
    run_dir : str or Path
        The compression's run folder.
    at : float
        The L/L0 of the release (:func:`find_start`).
    time : float
        How long to follow the release, in tau.
    out : str or Path
        The release folder.
    **kwargs
        Those of :class:`ReleaseRun`.

    Returns
    -------
    tuple of (Path, ReleaseStart)
        (release folder, the start used).
    """
    start = find_start(run_dir, at)
    scene = load_scene(Path(run_dir) / "scene.toml")
    return ReleaseRun(scene, start, out, time, **kwargs).run(), start


def load_release_scene(path: str | Path) -> tuple[Scene, dict]:
    """A scene file with a [release] table (``at``, ``time``; scene.ReleaseParams).

    Parameters
    ----------
    path : str or Path
        The scene file.

    Returns
    -------
    scene : Scene
        The compression scene with walls.target = at and run.steps None.
    table : dict
        {"at": at, "time": time}: ``at`` (L/L0, default walls.target) and ``time`` (tau).

    Raises
    ------
    SceneError
        If the scene has no [release] table.
    """
    scene = load_scene(path)
    if scene.release is None:
        raise SceneError(f"{path}: release: the scene has no [release] table (keys: at, time)")
    at = scene.walls.target if scene.release.at is None else scene.release.at
    scene = replace(scene, **{"walls.target": at, "run.steps": None})
    return scene, {"at": at, "time": scene.release.time}


def release_scene(
    path,
    out,
    *,
    at: float | None = None,
    time: float | None = None,
    overwrite: bool = False,
    platform: str | None = None,
    progress: bool = True,
    **kwargs,
) -> tuple[Path, ReleaseStart]:
    """Compress the scene of ``path`` to its [release] ``at`` into OUT/compression, then release it.

    The release starts from the final checkpoint and runs for ``time`` tau into OUT/release.  A finished
    compression of the same scene already in OUT/compression is reused (``overwrite`` then replaces the
    release only; delete the folder to compress again).

    Parameters
    ----------
    path : str or Path
        A scene file with a [release] table.
    out : str or Path
        The folder that gets ``compression`` and ``release``.
    at : float, optional
        L/L0 of the release; overrides the table's.
    time : float, optional
        tau to follow the release; overrides the table's.
    overwrite : bool, default False
        Replace runs the folders already hold.
    platform : str, optional
        OpenMM platform name (overrides run.platform).
    progress : bool, default True
        Show progress bars.
    **kwargs
        Go to :class:`ReleaseRun`.

    Returns
    -------
    tuple of (Path, ReleaseStart)
        (release folder, start).
    """
    scene, table = load_release_scene(path)
    if at is not None:
        scene = replace(scene, **{"walls.target": float(at)})
    time = table["time"] if time is None else time
    out = Path(out)
    comp = out / "compression"
    wanted = on_platform(scene, platform)
    reuse = read_status(comp)["status"] == "finished" and comparable_scene(
        load_scene(comp / "scene.toml")
    ) == comparable_scene(wanted)
    if not reuse:
        Run(scene, comp, overwrite=overwrite, platform=platform, progress=progress).run()
    start = find_start(comp, scene.walls.target, prefer="checkpoint")
    if reuse:
        start.notes.append(f"the finished compression in {comp} was reused")
    return ReleaseRun(
        load_scene(comp / "scene.toml"),
        start,
        out / "release",
        time,
        overwrite=overwrite,
        platform=platform,
        progress=progress,
        **kwargs,
    ).run(), start
