"""Where a release starts: the saved state of a compression run nearest to a chosen L/L0.

From a run folder, the nearest saved state is either the folder's checkpoint (positions and
velocities, exact) or a frame of ``trajectory.dcd`` (positions only, in single precision; the
velocities are then drawn at the scene's temperature).  Ties go to the checkpoint.  What was used is
stated (:meth:`ReleaseStart.describe`, ``release.toml``).  With ``plasticity = "permanent_set"`` only
the checkpoint carries the set rest angles, so only the checkpoint is used; the error then says to
run the compression with ``walls.target`` at the release point.  run/release.py runs the release.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import openmm
import pandas as pd

from ..model.forces import build_system
from ..model.scene import Scene
from .folder import REST_ANGLES_FILE, dcd_layout, frame_step, load_rest_angles, run_first_step
from .integrity import checksum_problem, dcd_problem, read_report, read_run_scene, read_topology
from .platform import get_platform, make_integrator
from .restart import STATE_FILE, load_state
from .wall_track import report_track

__all__ = ["AT_TOLERANCE", "ReleaseError", "ReleaseStart", "reached_range", "find_start"]

#: How far outside the reached L/L0 range a request may lie and still count as reached.
AT_TOLERANCE = 1e-6


class ReleaseError(ValueError):
    """A release cannot start as asked (an L/L0 never reached, no moving wall, no saved state)."""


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


class _Track:
    """(time, L/L0) of a compression at a step (run/wall_track.py's report_track), with the
    checkpoint's own wall position where it is known (a quasistatic or adaptive wall's)."""

    def __init__(self, run_dir: Path, scene: Scene):
        self.steady = scene.walls.mode == "steady"
        report = (
            read_report(run_dir)
            if (run_dir / "report.csv").exists()
            else pd.DataFrame({"step": [], "time": [], "L_over_L0": []})
        )
        self.steps = report["step"].to_numpy(dtype=int)
        self.time, self.L = report_track(scene, report, "time"), report_track(scene, report)
        self.known: dict[int, tuple[float, float]] = {}

    def remember(self, step: int, time: float, L: float | None) -> None:
        """The checkpoint's own wall position (a steady wall's follows from its step)."""
        if L is not None and not self.steady:
            self.known[int(step)] = (float(time), float(L))

    def at(self, step: int) -> tuple[float, float]:
        return self.known.get(step) or (self.time(step), self.L(step))

    def L_over_L0(self, step: int) -> float:
        return self.at(step)[1]


def _frame_steps(run_dir: Path, scene: Scene) -> list[int]:
    """The steps of the frames on disk in the run folder's trajectory.dcd, derived from their
    index, run.trajectory_interval and the run's first step (folder.frame_step), not from the DCD
    header, which OpenMM rewrites once a run passes 2^31 steps."""
    layout = dcd_layout(run_dir / "trajectory.dcd")
    n = 0 if layout is None else layout["n_frames"]
    first, interval = run_first_step(run_dir), scene.run.trajectory_interval
    return [frame_step(k, interval, first) for k in range(n)]


def _checkpoint_state(run_dir: Path, scene: Scene):
    """(step, time, positions, velocities) of the run's checkpoint, loaded on the run's platform."""
    built = build_system(scene)
    r = scene.run
    platform, props = get_platform(r.platform, r.precision, r.threads)
    damaged = checksum_problem(run_dir / "checkpoint.chk")
    if damaged:
        raise RuntimeError(damaged)
    context = openmm.Context(built.system, make_integrator(scene), platform, props)
    with open(run_dir / "checkpoint.chk", "rb") as fh:
        context.loadCheckpoint(fh.read())
    st = context.getState(getPositions=True, getVelocities=True)
    L = None
    if "wall_moving" in built.groups:  # the wall where the checkpoint holds it
        L = built.wall_length(context.getParameter("wall_moving_z")) / built.lattice.length
    return (
        context.getStepCount(),
        st.getTime()._value,
        st.getPositions(asNumpy=True)._value.copy(),
        st.getVelocities(asNumpy=True)._value.copy(),
        L,
    )


def reached_range(
    run_dir: str | Path, checkpoint_step: int | None = None, checkpoint_L: float | None = None
) -> tuple[float, float, int]:
    """(lowest, highest) L/L0 a compression run has reached, and its last step on disk.

    The last step is the largest step of report.csv, trajectory.dcd and ``checkpoint_step`` (the final
    checkpoint of a run lies at its last step, which need not be a report step).

    Parameters
    ----------
    run_dir : str or Path
        The compression's run folder.
    checkpoint_step : int, optional
        The step of its checkpoint, when known.
    checkpoint_L : float, optional
        L/L0 at the checkpoint (its wall's position), when known; else it follows from the step (a
        steady wall) or from report.csv (a quasistatic or adaptive one).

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
    scene = read_run_scene(run_dir)
    track = _Track(run_dir, scene)
    if checkpoint_step is not None:
        track.remember(checkpoint_step, 0.0, checkpoint_L)
    return _reached(run_dir, scene, track, checkpoint_step)


def _reached(
    run_dir: Path, scene: Scene, track: _Track, checkpoint_step: int | None
) -> tuple[float, float, int]:
    """:func:`reached_range` with the run's scene and track at hand."""
    frames = _frame_steps(run_dir, scene)
    last = max(
        [
            0,
            *track.steps.tolist(),
            *frames[-1:],
            *([checkpoint_step] if checkpoint_step is not None else []),
        ]
    )
    ends = (1.0, track.L_over_L0(last))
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
    scene = read_run_scene(run_dir)
    if scene.walls is None or scene.walls.v == 0:
        raise ReleaseError(f"{run_dir}: the run's walls do not move; there is no compression to release")
    at = float(at)
    permanent = scene.shell.plasticity == "permanent_set"
    candidates = []  # (distance, order, kind, step, frame)
    notes = []
    ck_state = None
    track = _Track(run_dir, scene)
    if (run_dir / "checkpoint.chk").exists():
        try:
            ck_state = _checkpoint_state(run_dir, scene)
            track.remember(ck_state[0], ck_state[1], ck_state[4])
            candidates.append((abs(track.L_over_L0(ck_state[0]) - at), 0, "checkpoint", ck_state[0], None))
        except (openmm.OpenMMException, RuntimeError) as exc:
            why = (
                f"the checkpoint could not be read on the {scene.run.platform} platform here "
                f"({str(exc).splitlines()[0]})"
            )
            if (run_dir / STATE_FILE).exists() and not checksum_problem(run_dir / STATE_FILE):
                # the same step's state, portable
                st = load_state(run_dir / STATE_FILE)
                ck_state = (
                    int(st.getStepCount()),
                    st.getTime()._value,
                    st.getPositions(asNumpy=True)._value.copy(),
                    st.getVelocities(asNumpy=True)._value.copy(),
                    None,
                )
                candidates.append(
                    (abs(track.L_over_L0(ck_state[0]) - at), 0, "checkpoint", ck_state[0], None)
                )
                notes.append(f"{why}, so its {STATE_FILE} (the same step, portable) was used")
            else:
                notes.append(f"{why}, so frames only were considered")
    lo, hi, last = _reached(run_dir, scene, track, None if ck_state is None else ck_state[0])
    if not (lo - AT_TOLERANCE <= at <= hi + AT_TOLERANCE):
        raise ReleaseError(
            f"{run_dir}: the run never reached L/L0 = {at:g}: it went from L/L0 = 1 to "
            f"{track.L_over_L0(last):.6g} (step {last}); release within [{lo:.6g}, {hi:.6g}], "
            "or continue the compression (omm-coreshell run SCENE --out RUN --resume, SCENE with a deeper "
            "walls.target)"
        )
    bad_frames = dcd_problem(run_dir / "trajectory.dcd", scene.shell.n_beads)
    if bad_frames:
        notes.append(f"{bad_frames}, so its frames were not considered")
    if not permanent and prefer == "nearest" and not bad_frames:
        for k, step in enumerate(_frame_steps(run_dir, scene)):
            candidates.append((abs(track.L_over_L0(step) - at), 1, "frame", step, k))
    if not candidates:
        raise ReleaseError(
            f"{run_dir}: holds no readable checkpoint" + ("" if permanent else " and no frames")
        )
    _, _, kind, step, frame = min(candidates)
    L = track.L_over_L0(step)
    if permanent and abs(L - at) > 1e-3:
        raise ReleaseError(
            f"{run_dir}: a permanent_set shell can be released only from its checkpoint (the "
            f"frames do not hold the set rest angles), which is at L/L0 = {L:.6g}, not {at:g}; "
            f"run the compression with walls.target = {at:g}"
        )
    rest = None
    if kind == "checkpoint":
        step, time, x, v, _ = ck_state
        if permanent:
            rest = load_rest_angles(run_dir / REST_ANGLES_FILE, step)
    else:
        import mdtraj as md

        from .quiet import keep_off_stdout

        with keep_off_stdout():
            traj = md.load_frame(str(run_dir / "trajectory.dcd"), frame, top=read_topology(run_dir))
        x, v, time = traj.xyz[0].astype(float), None, track.at(step)[0]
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
