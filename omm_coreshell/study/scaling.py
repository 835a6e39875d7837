"""The scenes of an experiment at a size: the study's tables (:mod:`.tables`) turned into scenes.

:func:`points` gives the scenes of an experiment at a size (TABLE's changes over STUDY, the size's
report, frame and checkpoint intervals from :func:`intervals`); the ``similar`` size is computed
(:func:`similar_entry`): the full size shrunk by one factor per experiment (:func:`similar_factor`),
so the dimensionless groups that select the modes (:func:`groups`: R0/t, gap/t, L0/R0 and the
Euler-to-local ratio R0^3/(L0^2 t)) are the study's.  :func:`cost` counts the bead-steps.
Reduced LJ units.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..analysis.modes import shortest_wavelength
from ..model.schema import GAP, apply_changes, scene_from_dict
from .tables import SAMPLING, SIMILAR, SIMILAR_EXTRA, SIMILAR_POINTS, SIZES, STUDY, TABLE

__all__ = [
    "PointSpec",
    "groups",
    "similar_factor",
    "similar_entry",
    "scene_tables",
    "intervals",
    "entry_of",
    "points",
    "cost",
    "SIZES",
]


def groups(scene) -> dict:
    """The dimensionless groups that select the modes (docs/model.md, "The study's experiments").

    Parameters
    ----------
    scene : Scene
        The scene.

    Returns
    -------
    dict
        "R0/t", "gap/t" (NaN without a core), "L0/R0" and the Euler-to-local ratio "R0^3/(L0^2 t)",
        with L0 the requested length; and the shortest buckling wavelength in lattice spacings,
        "lambda/a0".
    """
    sh = scene.shell
    gap = sh.R0 - scene.core.R_in if scene.core is not None else float("nan")
    return {
        "R0/t": sh.R0 / sh.thickness,
        "gap/t": gap / sh.thickness,
        "L0/R0": sh.L0 / sh.R0,
        "R0^3/(L0^2 t)": sh.R0**3 / (sh.L0**2 * sh.thickness),
        "lambda/a0": shortest_wavelength(sh.R0, sh.thickness) / sh.a0,
    }


def _full_point_tables(name: str) -> list[tuple[str, dict, dict]]:
    """(label, changes, tables) of every full-size point of ``name``."""
    entry = TABLE[name]["full"]
    return [
        (label, {**entry["scene"], **more}, scene_tables({**entry["scene"], **more}))
        for label, more in entry["points"]
    ]


def similar_factor(name: str, factor: float | None = None) -> float:
    """The factor of experiment ``name`` at the similar size.

    ``factor`` (default SIMILAR's), raised where needed so that every point's shortest wavelength
    stays >= SIMILAR["lambda_min"] a0 (one factor for all the points of an experiment, so its
    comparisons keep their proportions); at most 1.

    Parameters
    ----------
    name : str
        The experiment.
    factor : float, optional
        The factor asked for, in (0, 1]; default ``SIMILAR["factor"]``.

    Returns
    -------
    float
        The factor used.

    Raises
    ------
    ValueError
        If ``factor`` is not in (0, 1].
    """
    f = SIMILAR["factor"] if factor is None else float(factor)
    if not 0 < f <= 1:
        raise ValueError(f"similar factor must be in (0, 1], got {f}")
    keep = SIMILAR_POINTS.get(name)
    for label, _, t in _full_point_tables(name):
        if keep is not None and label not in keep:
            continue
        sh = t["shell"]
        f = max(f, SIMILAR["lambda_min"] * sh["a0"] / shortest_wavelength(sh["R0"], sh["t"]))
    return min(f, 1.0)


def similar_entry(name: str, factor: float | None = None) -> dict:
    """TABLE[name]["similar"]: the full size's points shrunk by :func:`similar_factor`.

    R0, t, the gap and L0 times the factor, the rate, time step and depth of :data:`SIMILAR` (a
    full-size variation of v or dt kept as a ratio), as dotted changes over STUDY; only the points of
    :data:`SIMILAR_POINTS` where it names the experiment.

    Parameters
    ----------
    name : str
        The experiment.
    factor : float, optional
        As for :func:`similar_factor`.

    Returns
    -------
    dict
        An entry like TABLE's: "scene" ({}), "points" ((label, changes) each), "factor" and, for
        releases, "release" (the full size's ``at`` values no shallower than the depth, and
        SIMILAR's time).
    """
    f = similar_factor(name, factor)
    full = TABLE[name]["full"]
    base = scene_tables(full["scene"])
    pts = []
    keep = SIMILAR_POINTS.get(name)
    for label, _, t in _full_point_tables(name):
        if keep is not None and label not in keep:
            continue
        sh, dyn, walls = t["shell"], t["dynamics"], t["walls"]
        thick = sh["t"] >= 1.0  # the study's thick shells have t = 2.3, its thin ones 0.23
        ch = {
            "shell.R0": f * sh["R0"],
            "shell.L0": f * sh["L0"],
            "shell.t": f * sh["t"],
            "walls.v": SIMILAR["v"] * walls["v"] / base["walls"]["v"],
            "walls.target": max(SIMILAR["target"], walls["target"]),
            "dynamics.dt": SIMILAR["dt_thick" if thick else "dt_thin"] * dyn["dt"] / STUDY["dynamics"]["dt"],
        }
        if t.get("core") is not None:
            ch[GAP] = f * (sh["R0"] - t["core"]["R_in"])
        for key in ("shell.ks", "shell.plasticity", "dynamics.temperature"):
            section, k = key.split(".")
            if t[section][k] != STUDY[section][k]:
                ch[key] = t[section][k]
        pts.append((label, ch))
    by_label = dict(pts)
    for label, like, more in SIMILAR_EXTRA.get(name, ()):
        pts.append((label, {**by_label[like], **more}))
    out = {"scene": {}, "points": pts, "factor": f}
    if "release" in full:
        depth = max(SIMILAR["target"], *(ch["walls.target"] for _, ch in pts))
        out["release"] = {
            "at": tuple(a for a in full["release"]["at"] if a >= depth),
            "time": SIMILAR["release_time"],
        }
    return out


# ---------------------------------------------------------------------------------------------
# Scenes of an experiment at a size


def scene_tables(changes: dict) -> dict:
    """STUDY with dotted ``changes`` applied (:func:`~omm_coreshell.model.schema.apply_changes`:
    ``gap`` sets core.R_in = shell.R0 - gap, last).

    Parameters
    ----------
    changes : dict
        Dotted scene key (or ``gap``, sigma) -> value.

    Returns
    -------
    dict
        The scene tables (a deep copy of STUDY), unvalidated.
    """
    return apply_changes(STUDY, changes)


def intervals(tables: dict, size: str) -> dict:
    """run.report_interval, trajectory_interval and checkpoint_interval (steps) from the size's spacings.

    interval = dx L0 / (|v| dt), at least 1, with dx the size's spacing in L/L0 (:data:`SAMPLING`);
    the trajectory interval is a multiple of the report interval, the checkpoint interval a multiple
    of the trajectory interval.

    Parameters
    ----------
    tables : dict
        The scene tables (with moving walls).
    size : str
        One of :data:`SIZES`.

    Returns
    -------
    dict
        The three dotted keys -> steps.
    """
    s = SAMPLING[size]
    scene = scene_from_dict(tables)
    step_dx = abs(scene.walls.v) * scene.dynamics.dt / scene.shell.length  # L/L0 per step
    rep = max(1, round(s["report_dx"] / step_dx))
    frame = max(rep, round(s["frame_dx"] / step_dx / rep) * rep)
    return {
        "run.report_interval": rep,
        "run.trajectory_interval": frame,
        "run.checkpoint_interval": frame * s["frames_per_checkpoint"],
    }


@dataclass
class PointSpec:
    """One scene of an experiment: its label, its dotted changes over STUDY, its tables.

    Parameters
    ----------
    label : str
        The point's label.
    changes : dict
        Its dotted changes over STUDY.
    tables : dict
        Its scene tables (:func:`scene_tables` of ``changes``).
    """

    label: str
    changes: dict
    tables: dict


def entry_of(name: str, size: str, factor: float | None = None) -> dict:
    """TABLE[name][size], or for ``similar`` :func:`similar_entry`.

    Parameters
    ----------
    name : str
        The experiment.
    size : str
        One of :data:`SIZES`.
    factor : float, optional
        The similar size's scale factor.

    Returns
    -------
    dict
        The entry: "scene", "points" and, for releases, "release".
    """
    return similar_entry(name, factor) if size == "similar" else TABLE[name][size]


def points(
    name: str,
    size: str,
    platform: str | None = None,
    extra: dict | None = None,
    factor: float | None = None,
) -> list[PointSpec]:
    """The scenes of experiment ``name`` at ``size``.

    TABLE's scene and point changes over STUDY (:func:`similar_entry` for ``similar``, with its
    ``factor``), then ``extra`` (dotted changes for every point: a less-scaled check, ``--set``), with
    the size's report, frame and checkpoint intervals, and ``run.platform`` if given.

    Parameters
    ----------
    name : str
        The experiment.
    size : str
        One of :data:`SIZES`.
    platform : str, optional
        OpenMM platform for every point.
    extra : dict, optional
        Dotted changes for every point.
    factor : float, optional
        The similar size's scale factor.

    Returns
    -------
    list of PointSpec
        One per point, in TABLE's order.
    """
    entry = entry_of(name, size, factor)
    out = []
    for label, more in entry["points"]:
        changes = {**entry["scene"], **more, **(extra or {})}
        if platform:
            changes["run.platform"] = platform
        tables = scene_tables(changes)
        changes.update(intervals(tables, size))
        out.append(PointSpec(label, changes, scene_tables(changes)))
    return out


def cost(specs: list[PointSpec]) -> dict:
    """Beads, steps and bead-steps of each scene (release time not included).

    Parameters
    ----------
    specs : list of PointSpec
        The scenes.

    Returns
    -------
    dict
        "points": one dict per scene (label, n_beads, n_steps, bead_steps); "bead_steps": their sum.
    """
    rows = []
    for p in specs:
        s = scene_from_dict(p.tables)
        rows.append(
            {
                "label": p.label,
                "n_beads": s.shell.n_beads,
                "n_steps": s.n_steps,
                "bead_steps": s.shell.n_beads * s.n_steps,
            }
        )
    return {"points": rows, "bead_steps": sum(r["bead_steps"] for r in rows)}
