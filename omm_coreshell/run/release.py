"""Release runs: compress, remove the moving wall at once, watch the shell recoil and relax.

A release starts from a state of a compression run (docs/model.md, experiment 4):

- from a **run folder** at a chosen L/L0: the nearest saved state, the
  checkpoint or a trajectory frame (run/release_start.py finds it:
  :func:`find_start`, :class:`ReleaseStart`; their names are importable
  from here too);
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
a compression run (:data:`omm_coreshell.run.sampling.COLUMNS`; ``L`` and
``L_over_L0`` hold their values at the release, the wall being gone;
``F_wall`` is 0) and three more: ``t_release`` (tau since the release),
``z_free`` (sigma, mean z of the top ring, the free end) and ``v_recoil``
(sigma/tau, mean z velocity of the top ring: positive when the free end moves
away from the fixed wall).  The first row is the state at the release, the last the state at
its end (whether or not a report step).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..model.forces import BuiltSystem, build_system
from ..model.scene import Scene, SceneError, load_scene, parse_toml, replace, toml_value
from .folder import RELEASE_FILE, RUN_FILES, RunFolderError, comparable_scene, read_status, write_description
from .integrity import read_run_scene
from .ownership import check_folder
from .platform import kelvin, on_platform
from .release_start import ReleaseError, ReleaseStart, find_start, reached_range
from .reporters import CSVReporter
from .runner import Run
from .sampling import COLUMNS

__all__ = [
    "ReleaseError",  # ReleaseError, ReleaseStart, reached_range, find_start: from release_start.py
    "ReleaseStart",
    "reached_range",
    "find_start",
    "ReleaseRun",
    "build_release_system",
    "release_run",
    "release_scene",
    "load_release_scene",
    "release_columns",
    "RELEASE_FILE",
    "read_release",
]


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
# Reporting
def release_columns(L: float, time: float) -> list:
    """The columns of a release's report.csv, given the release's L and time.

    The compression's columns (:data:`~omm_coreshell.run.sampling.COLUMNS`) with ``L`` and
    ``L_over_L0`` frozen at the release (the wall is gone), then ``t_release`` (tau since the
    release), ``z_free`` (sigma, mean z of the top ring) and ``v_recoil`` (sigma/tau, its mean z
    velocity).

    Parameters
    ----------
    L : float
        The wall distance at the release, in sigma.
    time : float
        The time of the release, in tau.

    Returns
    -------
    list
        (name, unit, getter(sample, built)) per column; the getters read velocities.
    """
    frozen = {"L": lambda s, b: L, "L_over_L0": lambda s, b: L / b.scene.shell.length}

    def top(b) -> np.ndarray:
        return b.lattice.end_rings[1]

    return [
        *[(name, unit, frozen.get(name, get)) for name, unit, get in COLUMNS],
        ("t_release", "tau", lambda s, b: s.time - time),
        ("z_free", "sigma", lambda s, b: float(s.positions[top(b), 2].mean())),
        ("v_recoil", "sigma/tau", lambda s, b: float(s.velocities[top(b), 2].mean())),
    ]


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
    release's columns (:func:`release_columns`), a row at the release and one at its end.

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
        self.out = check_folder(out, overwrite)
        self.overwrite = overwrite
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
            if not (time > 0 and math.isfinite(time)):
                raise ReleaseError(f"the release time must be a positive, finite number of tau, got {time}")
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
        return build_release_system(self.scene)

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
            columns=release_columns(self.release_L, self.release_time),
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
    if str(out).strip() and Path(out).resolve() == Path(run_dir).resolve():
        raise ReleaseError(
            f"{out}: is the run folder the release starts from; a release there would replace the "
            "compression it is made from: choose another folder"
        )
    start = find_start(run_dir, at)
    scene = read_run_scene(run_dir)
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
