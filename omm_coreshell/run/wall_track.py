"""Where a run's moving wall was at a step, for every protocol (walls.protocol): a steady wall's
position follows from the step (L = L0 + v t, the wall held at each chunk's mid-time); a
quasistatic or adaptive wall does not move at v, so its position is report.csv's, interpolated
between rows.  Read by the release (the start's L/L0), the analysis and the export (each frame's
L/L0, time and wall energy).
"""

from __future__ import annotations

import numpy as np

__all__ = ["wall_position", "wall_track", "report_track"]


def wall_position(built, step: int) -> float:
    """z of the moving wall during the chunk that ends at ``step`` (sigma).

    The wall driver holds the wall at the chunk's mid-time, so after ``step``
    steps (a multiple of walls.update_interval, >= one interval) the energies
    were read with ``z = z0 + v dt (step - interval/2)``.

    Parameters
    ----------
    built : BuiltSystem
        The system; its scene must have walls.
    step : int
        Steps since the start; values below one interval count as one interval.

    Returns
    -------
    float
        z of the moving wall, in sigma.
    """
    w, d = built.scene.walls, built.scene.dynamics
    ui = w.update_interval
    return built.wall_z0[1] + w.v * d.dt * (max(step, ui) - 0.5 * ui)


def wall_track(built, report):
    """The moving wall's z at a frame's step, for any protocol: a function ``step -> z``.

    A steady wall's is :func:`wall_position` (from the step).  A quasistatic or adaptive wall does
    not move at v, so its position is report.csv's L (``L = z - z_fixed - 2 range``, the
    BuiltSystem's ``wall_length``), interpolated between rows: a quasistatic row's wall is where
    its relaxed state was read (the frames are at rows); an adaptive wall moves at a constant speed
    between rows and is held, as a steady one is, at its chunk's mid-time.

    Parameters
    ----------
    built : BuiltSystem
        The system; its scene must have walls.
    report : DataFrame
        The run's report.csv (columns step and L).

    Returns
    -------
    callable
        ``step -> z`` of the moving wall, in sigma.
    """
    w = built.scene.walls
    if w.mode == "steady":
        return lambda step: wall_position(built, step)
    steps = report["step"].to_numpy(dtype=float)
    L = report["L"].to_numpy(dtype=float)
    if not len(steps) or steps[0] > 0:  # an adaptive run's first row is after its first interval
        steps, L = np.r_[0.0, steps], np.r_[built.lattice.length, L]
    held = 0.0 if w.mode == "quasistatic" else 0.5 * w.update_interval
    z_of_L = built.wall_z0[0] + built.wall_offset

    def z(step: int) -> float:
        return float(np.interp(max(step - held, 0.0), steps, L)) + z_of_L

    return z


def report_track(scene, report, column: str = "L_over_L0"):
    """A report column (L/L0 or the time) at a frame's step, for any protocol: ``step -> value``.

    report.csv's value at a row's step; between rows, a steady wall's L0 + v t (t = step dt) and a
    quasistatic or adaptive wall's rows interpolated (their walls do not move at v); L/L0 is NaN
    without walls.

    Parameters
    ----------
    scene : Scene
        The run's scene.
    report : DataFrame
        Its report.csv (columns step and ``column``).
    column : str, default "L_over_L0"
        "L_over_L0" or "time".

    Returns
    -------
    callable
        ``step -> value``.
    """
    steps = report["step"].to_numpy()
    values = report[column].to_numpy(dtype=float)
    at_row = dict(zip(steps.tolist(), values.tolist()))
    if len(steps) and steps[0] > 0:  # an adaptive run's first row is after its first interval
        steps, values = np.r_[0, steps], np.r_[0.0 if column == "time" else 1.0, values]
    steady = scene.walls is None or scene.walls.mode == "steady"

    def value(step: int) -> float:
        if step in at_row:
            return float(at_row[step])
        if steady or not len(steps):
            t = step * scene.dynamics.dt
            if column == "time":
                return t
            return float(scene.L_over_L0(t)) if scene.walls is not None else float("nan")
        return float(np.interp(step, steps, values))

    return value
