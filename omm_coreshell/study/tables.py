"""Reproduce the study's experiments (docs/model.md) at four sizes: tiny, scaled, similar and full.

    omm-coreshell reproduce EXPERIMENT [--size tiny|scaled|similar|full] [--factor F] [--out DIR]
                                       [--publish DIR]
    omm-coreshell reproduce all --size scaled
    omm-coreshell reproduce list                     # experiments, sizes and their cost
    omm-coreshell reproduce EXPERIMENT --dry-run     # the scenes of a size, nothing run

Experiments (docs/model.md, "The study's experiments"):

- ``modemap_thin``, ``modemap_thick``: modes against L/L0 and the gap R0 - R_in (t = 0.23, 2.3);
- ``hardness``: modes against L/L0 and ks at R0 = 20, R_in = 16;
- ``response_thin``, ``response_thick``: E_b/E_s, E_tot/E_0, F/F_0 and Y against L/L0, transitions marked;
- ``force_curves``: F against L0 - L at R0 = 20, varying L0, R_in, v and t one at a time;
- ``force_plastic``: the same with the study's plasticity (softening), next to the elastic shell;
- ``release_elastic``, ``release_plastic``: remove the moving wall at a chosen L/L0, fit
  ``E_tot/E_0 = a exp(-t/tau) + E_min``, recoil of the free end.

**Sizes are data.**  :data:`STUDY` is the study's scene; :data:`TABLE` gives, for each experiment
and size, the dotted scene changes over STUDY (``"scene"``), the points (one scene each: a label
and more changes, ``"points"``) and, for releases, where and for how long (``"release"``).
:data:`SAMPLING` gives per size how often to report and save frames, as spacings in L/L0, turned
into step intervals per scene by :func:`intervals`.  ``full`` is the study's parameters; ``scaled``
finishes within about an hour per experiment on 2 cores; ``tiny`` is for the tests (nothing
physical should be read from it).  ``similar`` is ``full`` with R0, t, the gap and L0 of every point
shrunk by one factor per experiment (:func:`similar_factor`, :data:`SIMILAR`), so the dimensionless
groups that select the modes (:func:`groups`: R0/t, gap/t, L0/R0 and the Euler-to-local ratio
R0^3/(L0^2 t)) are the study's, at a faster rate and to a shallower depth.  The scaling choices and
their measured cost are in docs/results.md.

**Runs are shared.**  Every point of every experiment of one size is a point of one sweep
folder, ``OUT/runs/<hash>`` (omm_coreshell.sweep.execute, named by the hash of the resolved scene), so a
scene that two experiments need (the elastic reference of ``force_plastic`` is a point of
``force_curves``; a release starts from a compression of the force curves) is run once, and a
second call skips finished points and resumes unfinished ones.  Points run on Dask
(``run_sweep``): a local cluster of one worker by default (one run at a time, all cores), or any
cluster with ``--scheduler ADDRESS`` (full size).  ``OUT/<experiment>/points/`` links to the
experiment's point folders, so ``omm-coreshell collect`` and ``modemap`` work on it as on any
sweep folder.

Each experiment writes into ``OUT/<experiment>/`` its figure ``<experiment>.png`` and its tables
``<experiment>*.csv``; ``--publish DIR`` copies them there (docs/results/).  Reduced LJ units.
"""

from __future__ import annotations

import copy
import json
import math
import os
import shutil
import time as _time
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from ..analysis.modes import shortest_wavelength  # noqa: E402
from ..model.scene import scene_from_dict  # noqa: E402
from ..sweep.execute import run_sweep  # noqa: E402
from ..sweep.spec import GAP, sweep_from_dict  # noqa: E402

SIZES = ("tiny", "scaled", "similar", "full")

#: The study's scene (docs/model.md): R0 = 20, L0 = 200, ks = 2e5, v = -1e-4, T* = 0.01.
STUDY = {
    "shell": {
        "R0": 20.0,
        "L0": 200.0,
        "a0": 1.0,
        "ks": 2e5,
        "t": 0.23,
        "plasticity": "none",
        "yield_angle": 10.0,
        "rest_angles": "geometric",
        "excluded_volume": True,
    },
    "core": {"R_in": 19.0},
    "walls": {"v": -1e-4, "target": 0.5},
    "dynamics": {"temperature": 0.01, "friction": 1.0, "dt": 5e-4, "mass": 1.0, "seed": 1},
    "run": {"platform": "CPU"},
}

#: Per size: spacings in L/L0 of report rows and trajectory frames, frames per checkpoint, and the
#: release's report and frame spacings in tau.
SAMPLING = {
    "full": {
        "report_dx": 2.5e-5,
        "frame_dx": 5e-4,
        "frames_per_checkpoint": 20,
        "release_report_dt": 0.5,
        "release_frame_dt": 5.0,
    },
    "scaled": {
        "report_dx": 5e-4,
        "frame_dx": 2.5e-3,
        "frames_per_checkpoint": 20,
        "release_report_dt": 0.05,
        "release_frame_dt": 0.5,
    },
    "similar": {
        "report_dx": 5e-4,
        "frame_dx": 2e-3,
        "frames_per_checkpoint": 10,
        "release_report_dt": 0.05,
        "release_frame_dt": 0.5,
    },
    "tiny": {
        "report_dx": 2e-3,
        "frame_dx": 1e-2,
        "frames_per_checkpoint": 5,
        "release_report_dt": 0.02,
        "release_frame_dt": 0.2,
    },
}

# --- the scalings (docs/results.md says why and what each costs) --------------------------------
#: thin shells, scaled: 500x the study's rate, to L/L0 = 0.7, dt 1e-3 (issue 6's dt knob: F and
#: E_b/E_s errors within the seed-to-seed noise at twice the speed).
_FAST = {"walls.v": -0.05, "walls.target": 0.7}
_SCALED_THIN = {**_FAST, "dynamics.dt": 1e-3}
#: thick shells (t = 2.3, kb = 1.24e5) keep dt = 5e-4: their bending vibration puts 1e-3 near the
#: Verlet limit, and issue 6 measured dt only on thin shells.
_SCALED_THICK = {**_FAST, "dynamics.dt": 5e-4}
#: R0 = 20 shortened to L0 = 20 (thick shells must keep R0 = 20: shrunk, they buckle into an oval).
_R20 = {"shell.R0": 20.0, "shell.L0": 20.0}
#: thin shells whose study radius is 10 (and the thin maps): R0 = 10, L0 = 30.
_R10 = {"shell.R0": 10.0, "shell.L0": 30.0}
#: tiny: R0 = 4, L0 = 8 (250 beads), 1000x the study's rate, to L/L0 = 0.9.
_TINY = {"shell.R0": 4.0, "shell.L0": 8.0, "walls.v": -0.1, "walls.target": 0.9, "dynamics.dt": 1e-3}
_TINY_THICK = {**_TINY, "shell.t": 2.3, "dynamics.dt": 5e-4, "walls.target": 0.93}


def _gaps(values):
    return [(f"gap = {g:g}", {GAP: float(g)}) for g in values]


def _ks(values, dt_at_2e5):
    """ks points at fixed t; dt shrinks as 1/sqrt(ks) above 2e5 (the lattice's fastest period)."""
    return [
        (f"ks = {k:g}", {"shell.ks": float(k), "dynamics.dt": dt_at_2e5 * min(1.0, math.sqrt(2e5 / k))})
        for k in values
    ]


def _variations(base_label, *groups):
    """Force-curve points: the base, then one (variable, label, changes) per variation."""
    out = [(base_label, {})]
    for variable, values in groups:
        for label, changes in values:
            out.append((f"{variable}: {label}", changes))
    return out


TABLE = {
    "modemap_thin": {
        "full": {"scene": {}, "points": _gaps(range(1, 11))},
        "scaled": {"scene": {**_R10, **_SCALED_THIN}, "points": _gaps([1, 2, 5])},
        "tiny": {"scene": _TINY, "points": _gaps([1, 2])},
    },
    "modemap_thick": {
        "full": {"scene": {"shell.t": 2.3}, "points": _gaps(range(1, 11))},
        "scaled": {"scene": {"shell.t": 2.3, **_R20, **_SCALED_THICK}, "points": _gaps([1, 2, 4])},
        "tiny": {"scene": _TINY_THICK, "points": _gaps([1, 2])},
    },
    "hardness": {
        "full": {"scene": {"core.R_in": 16.0}, "points": _ks([5e4, 1e5, 2e5, 4e5, 8e5], 5e-4)},
        "scaled": {"scene": {**_R10, "core.R_in": 8.0, **_SCALED_THIN}, "points": _ks([5e4, 2e5, 4e5], 1e-3)},
        "tiny": {"scene": {**_TINY, "core.R_in": 3.0}, "points": _ks([1e5, 2e5], 1e-3)},
    },
    "response_thin": {
        "full": {"scene": {"shell.R0": 10.0, "core.R_in": 9.0}, "points": [("thin", {})]},
        "scaled": {"scene": {**_R10, "core.R_in": 9.0, **_SCALED_THIN}, "points": [("thin", {})]},
        "tiny": {"scene": {**_TINY, "core.R_in": 3.0}, "points": [("thin", {})]},
    },
    "response_thick": {
        "full": {"scene": {"shell.L0": 300.0, "shell.t": 2.3, "core.R_in": 18.0}, "points": [("thick", {})]},
        "scaled": {
            "scene": {"shell.t": 2.3, **_R20, "core.R_in": 18.0, **_SCALED_THICK},
            "points": [("thick", {})],
        },
        "tiny": {"scene": {**_TINY_THICK, "core.R_in": 2.0}, "points": [("thick", {})]},
    },
    "force_curves": {
        "full": {
            "scene": {"core.R_in": 18.0},
            "points": _variations(
                "base",
                ("L0", [("L0 = 100", {"shell.L0": 100.0}), ("L0 = 300", {"shell.L0": 300.0})]),
                ("R_in", [("R_in = 16", {"core.R_in": 16.0}), ("R_in = 12", {"core.R_in": 12.0})]),
                ("v", [("v = -5e-5", {"walls.v": -5e-5}), ("v = -2e-4", {"walls.v": -2e-4})]),
                ("t", [("t = 2.3", {"shell.t": 2.3})]),
            ),
        },
        "scaled": {
            "scene": {**_R20, "core.R_in": 18.0, **_SCALED_THIN},
            "points": _variations(
                "base",
                ("L0", [("L0 = 30", {"shell.L0": 30.0})]),
                ("R_in", [("R_in = 16", {"core.R_in": 16.0})]),
                ("v", [("v = -0.025", {"walls.v": -0.025})]),  # half the scaled rate: the check of the rate
                ("t", [("t = 2.3", {"shell.t": 2.3, "dynamics.dt": 5e-4})]),
            ),
        },
        "tiny": {
            "scene": {**_TINY, "core.R_in": 3.0},
            "points": _variations(
                "base",
                ("L0", [("L0 = 10", {"shell.L0": 10.0})]),
                ("R_in", [("R_in = 2.5", {"core.R_in": 2.5})]),
                ("v", [("v = -0.05", {"walls.v": -0.05})]),
                ("t", [("t = 2.3", {"shell.t": 2.3, "dynamics.dt": 5e-4, "walls.target": 0.93})]),
            ),
        },
    },
    "force_plastic": {
        "full": {
            "scene": {"shell.L0": 300.0, "core.R_in": 18.0},
            "points": [("softening", {"shell.plasticity": "softening"}), ("elastic", {})],
        },
        "scaled": {
            "scene": {**_R20, "core.R_in": 18.0, **_SCALED_THIN},
            "points": [("softening", {"shell.plasticity": "softening"}), ("elastic", {})],
        },
        "tiny": {
            "scene": {**_TINY, "core.R_in": 3.0},
            "points": [("softening", {"shell.plasticity": "softening"}), ("elastic", {})],
        },
    },
    "release_elastic": {
        "full": {
            "scene": {"core.R_in": 18.0, "walls.target": 0.7},
            "points": [
                ("base", {}),
                ("ks = 4e5", {"shell.ks": 4e5, "dynamics.dt": 3.5e-4}),
                ("gap = 4", {GAP: 4.0}),
                ("T* = 0.05", {"dynamics.temperature": 0.05}),
            ],
            "release": {"at": (0.7, 0.55), "time": 500.0},
        },
        "scaled": {
            "scene": {**_R20, "core.R_in": 18.0, **_SCALED_THIN},
            "points": [("base", {})],
            "release": {"at": (0.8, 0.72), "time": 20.0},
        },
        "tiny": {
            "scene": {**_TINY, "core.R_in": 3.0},
            "points": [("base", {})],
            "release": {"at": (0.92,), "time": 2.0},
        },
    },
    "release_plastic": {
        "full": {
            "scene": {"core.R_in": 18.0, "walls.target": 0.7, "shell.plasticity": "softening"},
            "points": [
                ("base", {}),
                ("ks = 4e5", {"shell.ks": 4e5, "dynamics.dt": 3.5e-4}),
                ("gap = 4", {GAP: 4.0}),
                ("T* = 0.05", {"dynamics.temperature": 0.05}),
            ],
            "release": {"at": (0.7, 0.55), "time": 500.0},
        },
        "scaled": {
            "scene": {**_R20, "core.R_in": 18.0, **_SCALED_THIN, "shell.plasticity": "softening"},
            "points": [("base", {})],
            "release": {"at": (0.8, 0.72), "time": 20.0},
        },
        "tiny": {
            "scene": {**_TINY, "core.R_in": 3.0, "shell.plasticity": "softening"},
            "points": [("base", {})],
            "release": {"at": (0.92,), "time": 2.0},
        },
    },
}


# ---------------------------------------------------------------------------------------------
# The similar size: the full size shrunk by one factor, the dimensionless groups kept

#: ``similar``: the factor asked for (0.5: the thick shell R0 = 20, t = 2.3, R_in = 18, L0 = 300
#: becomes R0 = 10, t = 1.15, R_in = 9, L0 = 150, 10,962 beads); the shortest wavelength of a
#: shell's buckling (:func:`shortest_wavelength`) is kept at ``lambda_min`` a0 or more, which
#: raises the factor for thin shells (a0 stays 1, so a shrunk thin shell would buckle on the
#: lattice's own scale): 0.67 for R0 = 20, t = 0.23, 0.95 for the thin response shell R0 = 10,
#: t = 0.23.  5 a0 is the analysis' wrinkle wavelength (modes.ModeCriteria.lambda_wrinkle).
#: The rate is the scaled sizes' (|v| = 0.05: onsets converged there, docs/results.md), doubled
#: (-0.1, the rate of the first similar run; the rate is not a group the factor keeps: ks rho / v^2
#: is not kept at any size but full), dt 5e-4 for thick and thin shells alike (the thin response
#: shell at 0.95 blew up at dt = 1e-3, the scaled thin dt, in its second fold at L/L0 = 0.886,
#: docs/results.md), to L/L0 = 0.6 (or the full size's target where shallower); a
#: variation of v or dt in the full size is kept as a ratio.  Release times are the scaled size's.
SIMILAR = {
    "factor": 0.5,
    "lambda_min": 5.0,
    "v": -0.1,
    "dt_thick": 5e-4,
    "dt_thin": 5e-4,
    "target": 0.6,
    "release_time": 20.0,
}
#: The points of the full size that the similar size keeps (all where an experiment is absent):
#: the mode maps at the gaps where the study's trend changes (2: spiral, ladder, sagging; 5:
#: diamonds between ladder and sagging; 10: no sagging after the diamonds).
SIMILAR_POINTS = {
    "modemap_thin": ("gap = 2", "gap = 5", "gap = 10"),
    "modemap_thick": ("gap = 2", "gap = 5", "gap = 10"),
}
#: Points the similar size adds, as copies of a full-size point with more changes: the plastic force
#: curve with the three readings of "kb halved beyond a yield angle" side by side (docs/model.md).
SIMILAR_EXTRA = {
    "force_plastic": (
        ("torque_halved", "softening", {"shell.plasticity": "torque_halved"}),
        ("permanent_set", "softening", {"shell.plasticity": "permanent_set"}),
    ),
}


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


def _set(tables: dict, key: str, value) -> None:
    if key == GAP:
        tables.setdefault("core", {})["R_in"] = None  # placeholder, resolved last
        tables["__gap__"] = value
        return
    section, name = key.split(".", 1)
    tables.setdefault(section, {})[name] = value
    if section == "shell" and name in ("t", "kb"):
        tables["shell"].pop("kb" if name == "t" else "t", None)


def scene_tables(changes: dict) -> dict:
    """STUDY with dotted ``changes`` applied (``gap`` sets core.R_in = shell.R0 - gap, last).

    Parameters
    ----------
    changes : dict
        Dotted scene key (or ``gap``, sigma) -> value.

    Returns
    -------
    dict
        The scene tables (a deep copy of STUDY), unvalidated.
    """
    tables = copy.deepcopy(STUDY)
    for key, value in changes.items():
        _set(tables, key, value)
    gap = tables.pop("__gap__", None)
    if gap is not None:
        tables["core"]["R_in"] = tables["shell"]["R0"] - gap
    return tables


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


# ---------------------------------------------------------------------------------------------
# Running


@dataclass
class Context:
    """Where and how to run: the size, the output root, the Dask client or scheduler, the log.

    Parameters
    ----------
    size : str
        One of :data:`SIZES`.
    out : Path
        The output root.
    client : dask.distributed.Client, optional
        The Dask client to run on.
    scheduler : str, optional
        A Dask scheduler address or file (when there is no client).
    platform : str, optional
        OpenMM platform for every point.
    extra : dict, optional
        Dotted changes for every point.
    pictures : bool, default True
        Shell pictures in the response experiments.
    log : callable, default print
        Where progress lines go.
    factor : float, optional
        The similar size's scale factor.
    """

    size: str
    out: Path
    client: object = None
    scheduler: str | None = None
    platform: str | None = None
    extra: dict | None = None
    pictures: bool = True
    log: object = print
    factor: float | None = None

    @property
    def pool(self) -> Path:
        """The shared sweep folder, OUT/runs."""
        return self.out / "runs"

    def folder(self, name: str) -> Path:
        """OUT/<name>, made if missing.

        Parameters
        ----------
        name : str
            The experiment.

        Returns
        -------
        Path
            The folder.
        """
        d = self.out / name
        d.mkdir(parents=True, exist_ok=True)
        return d


def run_points(name: str, ctx: Context) -> list[tuple[PointSpec, Path]]:
    """Run (or skip, or resume) the points of an experiment in the shared sweep folder.

    The points are linked under OUT/<name>/points/ and listed in OUT/<name>/points.json.

    Parameters
    ----------
    name : str
        The experiment.
    ctx : Context
        Where and how to run.

    Returns
    -------
    list of tuple (PointSpec, Path)
        (spec, point folder) per point.

    Raises
    ------
    RuntimeError
        If any point failed, naming them.
    """
    specs = points(name, ctx.size, ctx.platform, ctx.extra, ctx.factor)
    base = copy.deepcopy(STUDY)
    data = {"base": base, "points": [_flat_point(p.changes) for p in specs]}
    sweep = sweep_from_dict(data)
    results = run_sweep(
        sweep, ctx.pool, client=ctx.client, scheduler=ctx.scheduler, n_workers=1, progress=False, log=ctx.log
    )
    failed = [r for r in results if r["status"] == "failed"]
    if failed:
        raise RuntimeError(
            f"{name}: {len(failed)} point(s) failed: "
            + "; ".join(f"{r['name']} {r['params']}: {r['error']}" for r in failed)
        )
    links = ctx.folder(name) / "points"
    links.mkdir(exist_ok=True)
    out = []
    index = []
    for spec, p in zip(specs, sweep.points):
        folder = ctx.pool / p.name
        link = links / p.name
        if not link.exists():
            os.symlink(os.path.relpath(folder, links), link)
        out.append((spec, folder))
        index.append({"label": spec.label, "point": p.name, "changes": spec.changes})
    (ctx.folder(name) / "points.json").write_text(json.dumps(index, indent=1) + "\n")
    return out


def _flat_point(changes: dict) -> dict:
    """A sweep point: dotted keys as given (the sweep merges them over STUDY)."""
    return dict(changes)


def analyze_point(folder: Path, pictures: bool = True) -> tuple[pd.DataFrame, pd.DataFrame, pd.DataFrame]:
    """(report, modes, transitions) of a point folder.

    analyze_run is called only when modes.csv is older than the trajectory or the report (or
    pictures are wanted and missing).

    Parameters
    ----------
    folder : Path
        The point's run folder.
    pictures : bool, default True
        Want the shell pictures.

    Returns
    -------
    report : DataFrame
        report.csv.
    modes : DataFrame
        modes.csv (an empty set of modes as "").
    transitions : DataFrame
        transitions.csv.
    """
    from ..analysis.pipeline import analyze_run

    modes_csv, tr_csv = folder / "modes.csv", folder / "transitions.csv"
    inputs = [folder / "trajectory.dcd", folder / "report.csv"]
    fresh = (
        modes_csv.exists()
        and tr_csv.exists()
        and all(modes_csv.stat().st_mtime >= f.stat().st_mtime for f in inputs)
    )
    if not fresh or (pictures and not (folder / "pictures").exists()):
        analyze_run(folder, pictures=pictures)
    report = pd.read_csv(folder / "report.csv")
    modes = pd.read_csv(modes_csv)
    modes["modes"] = modes["modes"].fillna("")
    return report, modes, pd.read_csv(tr_csv)


# ---------------------------------------------------------------------------------------------
# Tables (arrays in, tables out)


def mode_onsets(modes: pd.DataFrame) -> pd.DataFrame:
    """The order of the modes: one row per mode seen, in order of appearance.

    Parameters
    ----------
    modes : DataFrame
        modes.csv (columns L_over_L0, modes ';'-separated, Eb_Es, <mode>_Eb_Es).

    Returns
    -------
    DataFrame
        Columns mode, L_first (L/L0 of the first analyzed frame showing it), L_last, n_frames,
        Eb_Es_median (median over those frames of E_b/E_s on the mode's own region; NaN if the
        analysis gives none) and Eb_Es_shell (median of the whole shell's E_b/E_s there).
    """
    rows = {}
    x = modes["L_over_L0"].to_numpy(float)
    labels = modes["modes"].fillna("").astype(str).to_numpy()
    for i, lab in enumerate(labels):
        for m in [s for s in lab.split(";") if s]:
            r = rows.setdefault(m, {"mode": m, "first": i, "idx": []})
            r["idx"].append(i)
    out = []
    for m, r in sorted(rows.items(), key=lambda kv: kv[1]["first"]):
        idx = np.array(r["idx"])
        col = f"{m}_Eb_Es"
        region = modes[col].to_numpy(float)[idx] if col in modes else np.full(len(idx), np.nan)
        out.append(
            {
                "mode": m,
                "L_first": x[idx[0]],
                "L_last": x[idx[-1]],
                "n_frames": len(idx),
                "Eb_Es_median": float(np.nanmedian(region)) if np.isfinite(region).any() else np.nan,
                "Eb_Es_shell": float(np.nanmedian(modes["Eb_Es"].to_numpy(float)[idx])),
            }
        )
    return pd.DataFrame(out, columns=["mode", "L_first", "L_last", "n_frames", "Eb_Es_median", "Eb_Es_shell"])


def value_at(x: np.ndarray, y: np.ndarray, at) -> np.ndarray:
    """y linearly interpolated at ``at`` (x in any order; NaN outside the range of x).

    Parameters
    ----------
    x : array_like, shape (n,)
        Abscissae, any order.
    y : array_like, shape (n,)
        Ordinates.
    at : array_like
        Where to read y.

    Returns
    -------
    ndarray
        y at ``at``, shape of ``at``.
    """
    x, y = np.asarray(x, float), np.asarray(y, float)
    order = np.argsort(x)
    return np.interp(np.asarray(at, float), x[order], y[order], left=np.nan, right=np.nan)


def transitions_with_force(
    transitions: pd.DataFrame, report: pd.DataFrame, curves: pd.DataFrame
) -> pd.DataFrame:
    """transitions.csv with the wall force F, F/F_0 and E_b/E_s at each transition's L/L0.

    Parameters
    ----------
    transitions : DataFrame
        transitions.csv.
    report : DataFrame
        report.csv (L_over_L0, F_wall).
    curves : DataFrame
        :func:`~omm_coreshell.analysis.response.response_curves` (L_over_L0, F_over_F0, Eb_Es).

    Returns
    -------
    DataFrame
        A copy of ``transitions`` with the columns F (epsilon/sigma), F_over_F0 and Eb_Es.
    """
    tr = transitions.copy()
    at = tr["L_over_L0"].to_numpy(float)
    tr["F"] = value_at(report["L_over_L0"], report["F_wall"], at)
    tr["F_over_F0"] = value_at(curves["L_over_L0"], curves["F_over_F0"], at)
    tr["Eb_Es"] = value_at(curves["L_over_L0"], curves["Eb_Es"], at)
    return tr


def force_summary(
    report: pd.DataFrame,
    transitions: pd.DataFrame,
    L0: float,
    R0: float,
    t: float,
    ks: float,
    band=(0.2, 0.6),
) -> dict:
    """The force curve in numbers.

    report: report.csv (columns L, L_shell, F_wall); transitions: transitions.csv.  Returns
    F_max and where (``dL = L0 - L``, sigma), the first jump of F (dL, F just before and after,
    from transitions.csv), and the modulus of the loading branch: a straight line
    ``F = k (L0 - L_shell)`` fitted to the rows before the first jump of F (or F_max) with F
    between ``band`` times the largest F there
    (the shell's own length, not the walls', so the walls' soft indentation is left out),
    ``Y_initial = k L0 / A`` with A = 2 pi R0 t, next to the lattice's continuum value
    ``Y_lattice = 2 ks / (sqrt(3) t)`` (Y2D / t, docs/model.md).  Forces in epsilon/sigma, moduli in
    epsilon/sigma^3.

    Parameters
    ----------
    report : DataFrame
        report.csv (columns L, L_shell, F_wall, and L_over_L0 if present).
    transitions : DataFrame
        transitions.csv (its ``jump_F`` rows).
    L0 : float
        Built length, in sigma.
    R0 : float
        Radius, in sigma.
    t : float
        Thickness, in sigma.
    ks : float
        Stretching stiffness, in epsilon/sigma^2.
    band : tuple of float, default (0.2, 0.6)
        The fraction of the loading branch's largest F fitted.

    Returns
    -------
    dict
        F_max, dL_at_F_max, dL_first_jump, F_before_jump, F_after_jump (NaN without a jump),
        Y_initial (NaN with fewer than 3 rows in the band) and Y_lattice.
    """
    d = L0 - report["L"].to_numpy(float)
    d_shell = L0 - report["L_shell"].to_numpy(float)
    F = report["F_wall"].to_numpy(float)
    i = int(np.nanargmax(F))
    jumps = transitions[transitions["kind"] == "jump_F"] if len(transitions) else transitions
    first = jumps.iloc[0] if len(jumps) else None
    # the loading branch ends at the first jump of F (buckling), or at F_max if F never jumps
    x = report["L_over_L0"].to_numpy(float) if "L_over_L0" in report else 1 - d / L0
    before = np.flatnonzero(x > first["L_over_L0"]) if first is not None else np.arange(i + 1)
    end = int(np.nanargmax(F[: before[-1] + 1])) if len(before) else i  # the peak before the jump
    peak = float(F[end])
    idx = np.arange(len(F))
    sel = (idx <= end) & (F >= band[0] * peak) & (F <= band[1] * peak)
    k = float(np.polyfit(d_shell[sel], F[sel], 1)[0]) if sel.sum() >= 3 else np.nan
    return {
        "F_max": float(F[i]),
        "dL_at_F_max": float(d[i]),
        "dL_first_jump": float((1 - first["L_over_L0"]) * L0) if first is not None else np.nan,
        "F_before_jump": float(first["before"]) if first is not None else np.nan,
        "F_after_jump": float(first["after"]) if first is not None else np.nan,
        "Y_initial": k * L0 / (2 * np.pi * R0 * t),
        "Y_lattice": 2 * ks / (np.sqrt(3) * t),
    }


# ---------------------------------------------------------------------------------------------
# The experiments: one function each

EXPERIMENTS = {}


def experiment(fn):
    """Register ``fn`` in :data:`EXPERIMENTS` under its name (a decorator).

    Parameters
    ----------
    fn : callable
        ``fn(ctx: Context) -> dict``.

    Returns
    -------
    callable
        ``fn`` itself.
    """
    EXPERIMENTS[fn.__name__] = fn
    return fn


def _mode_map(name: str, ctx: Context, y: str, log_y: bool = False, title: str = "") -> dict:
    from ..sweep.collect import collect
    from ..sweep.modemap import plot_modemap

    runs = run_points(name, ctx)
    folder = ctx.folder(name)
    rows = []
    for spec, d in runs:
        _, modes, _ = analyze_point(d, pictures=False)
        on = mode_onsets(modes)
        on.insert(0, "point", d.name)
        on.insert(0, "label", spec.label)
        rows.append(on)
    summary = collect(folder / "points", reanalyze=False)
    fig, ax = plt.subplots(figsize=(8, 4.2), constrained_layout=True)
    plot_modemap(summary, x="L_over_L0", y=y, ax=ax, log_y=log_y, title=title)
    return _save(name, ctx, fig, {"": pd.concat(rows, ignore_index=True)})


def _save(name: str, ctx: Context, fig, tables: dict) -> dict:
    folder = ctx.folder(name)
    files = []
    png = folder / f"{name}.png"
    fig.savefig(png, dpi=110)
    plt.close(fig)
    files.append(png)
    for suffix, df in tables.items():
        path = folder / (f"{name}{'_' + suffix if suffix else ''}.csv")
        df.to_csv(path, index=False, float_format="%.10g")
        files.append(path)
    return {"name": name, "size": ctx.size, "files": files}


@experiment
def modemap_thin(ctx: Context) -> dict:
    """Mode against L/L0 and the gap, thin shell (t = 0.23).

    Parameters
    ----------
    ctx : Context
        Where and how to run.

    Returns
    -------
    dict
        {"name", "size", "files"}: the figure and tables written into OUT/<experiment>/.
    """
    return _mode_map("modemap_thin", ctx, y="gap", title=f"thin shell (t = 0.23), {ctx.size}")


@experiment
def modemap_thick(ctx: Context) -> dict:
    """Mode against L/L0 and the gap, thick shell (t = 2.3).

    Parameters
    ----------
    ctx : Context
        Where and how to run.

    Returns
    -------
    dict
        {"name", "size", "files"}: the figure and tables written into OUT/<experiment>/.
    """
    return _mode_map("modemap_thick", ctx, y="gap", title=f"thick shell (t = 2.3), {ctx.size}")


@experiment
def hardness(ctx: Context) -> dict:
    """Mode against L/L0 and ks at fixed t (R_in/R0 = 0.8).

    Parameters
    ----------
    ctx : Context
        Where and how to run.

    Returns
    -------
    dict
        {"name", "size", "files"}: the figure and tables written into OUT/<experiment>/.
    """
    return _mode_map("hardness", ctx, y="ks", log_y=True, title=f"hardness, thin shell, {ctx.size}")


def _response(name: str, ctx: Context) -> dict:
    from ..analysis.plot import plot_response
    from ..analysis.response import response_curves
    from ..model.scene import load_scene

    ((spec, d),) = run_points(name, ctx)
    report, modes, tr = analyze_point(d, pictures=ctx.pictures)
    scene = load_scene(d / "scene.toml")
    sh = scene.shell
    curves = response_curves(report, sh.length, sh.R0, sh.thickness)
    title = (
        f"{name} ({ctx.size}): R0 = {sh.R0:g}, L0 = {sh.length:.4g}, t = {sh.thickness:g}, "
        f"R_in = {scene.core.R_in:g}, v = {scene.walls.v:g}"
    )
    fig = plot_response(curves, tr, modes, title=title)
    result = _save(
        name,
        ctx,
        fig,
        {"modes": mode_onsets(modes), "transitions": transitions_with_force(tr, report, curves)},
    )
    montage = _shell_montage(d, tr, ctx.folder(name) / f"{name}_shells.png")
    if montage is not None:
        result["files"].append(montage)
    return result


def _shell_montage(run_dir: Path, transitions: pd.DataFrame, path: Path, n: int = 4) -> Path | None:
    """One PNG of up to ``n`` shell pictures of analyze_run: the first frame after each of the
    first changes of modes, and the last frame."""
    pics = sorted((run_dir / "pictures").glob("shell_*.png")) if (run_dir / "pictures").exists() else []
    if not pics:
        return None
    by_step = {int(p.stem.split("_")[1]): p for p in pics}
    steps = np.array(sorted(by_step))
    chosen = []
    for s in transitions.loc[transitions["kind"] == "modes", "step"] if len(transitions) else []:
        later = steps[steps >= s]
        if len(later) and by_step[int(later[0])] not in chosen:
            chosen.append(by_step[int(later[0])])
    chosen = chosen[: n - 1] + [by_step[int(steps[-1])]]
    chosen = list(dict.fromkeys(chosen))
    fig, axes = plt.subplots(len(chosen), 1, figsize=(8, 3.2 * len(chosen)), squeeze=False)
    for ax, p in zip(axes[:, 0], chosen):
        ax.imshow(plt.imread(p))
        ax.set_axis_off()
    fig.tight_layout(pad=0.2)
    fig.savefig(path, dpi=60)
    plt.close(fig)
    return path


@experiment
def response_thin(ctx: Context) -> dict:
    """E_b/E_s, E_tot/E_0, F/F_0 and Y against L/L0 of the thin shell (study: R0 = 10, R_in = 9, L0 = 200).

    Parameters
    ----------
    ctx : Context
        Where and how to run.

    Returns
    -------
    dict
        {"name", "size", "files"}: the figure and tables written into OUT/<experiment>/.
    """
    return _response("response_thin", ctx)


@experiment
def response_thick(ctx: Context) -> dict:
    """The same for the thick shell (study: R0 = 20, R_in = 18, L0 = 300, t = 2.3).

    Parameters
    ----------
    ctx : Context
        Where and how to run.

    Returns
    -------
    dict
        {"name", "size", "files"}: the figure and tables written into OUT/<experiment>/.
    """
    return _response("response_thick", ctx)


def _force(name: str, ctx: Context, groups: bool) -> dict:
    from ..model.scene import load_scene

    runs = run_points(name, ctx)
    rows, curves, onsets = [], [], []
    for spec, d in runs:
        report, modes, tr = analyze_point(d, pictures=False)
        sc = load_scene(d / "scene.toml")
        sh = sc.shell
        variable = spec.label.split(":")[0] if ":" in spec.label else "base"
        row = {
            "label": spec.label,
            "variable": variable,
            "point": d.name,
            "L0": sh.length,
            "R_in": sc.core.R_in,
            "v": sc.walls.v,
            "t": sh.thickness,
            "plasticity": sh.plasticity,
            **force_summary(report, tr, sh.length, sh.R0, sh.thickness, sh.ks),
        }
        on = mode_onsets(modes)
        row["modes"] = " > ".join(f"{m} ({x:.3f})" for m, x in zip(on["mode"], on["L_first"]))
        rows.append(row)
        on.insert(0, "point", d.name)
        on.insert(0, "label", spec.label)
        onsets.append(on)
        curves.append(
            (
                spec.label,
                variable,
                sh.length - report["L"].to_numpy(float),
                report["F_wall"].to_numpy(float),
                tr,
            )
        )
    table = pd.DataFrame(rows)
    if groups:
        variables = [v for v in dict.fromkeys(table["variable"]) if v != "base"]
        fig, axes = plt.subplots(
            1,
            max(1, len(variables)),
            figsize=(3.6 * max(1, len(variables)), 3.6),
            constrained_layout=True,
            squeeze=False,
        )
        for ax, var in zip(axes[0], variables):
            for label, v, x, F, tr in curves:
                if v in (var, "base"):
                    (line,) = ax.plot(x, F, lw=0.9, label=label.split(": ")[-1])
                    _mark_jumps(ax, tr, _L0_of(label, table), line.get_color())
            ax.set_title(f"varying {var}")
            ax.set_xlabel(r"$L_0 - L$ ($\sigma$)")
            ax.legend(frameon=False, fontsize=7)
            ax.tick_params(direction="in", top=True, right=True)
        axes[0][0].set_ylabel(r"$F$ ($\epsilon/\sigma$)")
    else:
        fig, ax = plt.subplots(figsize=(5.5, 3.8), constrained_layout=True)
        for (label, v, x, F, tr), row in zip(curves, rows):
            (line,) = ax.plot(x, F, lw=0.9, label=label)
            _mark_jumps(ax, tr, row["L0"], line.get_color())
        ax.set_xlabel(r"$L_0 - L$ ($\sigma$)")
        ax.set_ylabel(r"$F$ ($\epsilon/\sigma$)")
        ax.legend(frameon=False, fontsize=8)
        ax.tick_params(direction="in", top=True, right=True)
    fig.suptitle(f"{name} ({ctx.size})", fontsize=10)
    return _save(name, ctx, fig, {"": table, "modes": pd.concat(onsets, ignore_index=True)})


def _L0_of(label: str, table: pd.DataFrame) -> float:
    return float(table.loc[table["label"] == label, "L0"].iloc[0])


def _mark_jumps(ax, transitions: pd.DataFrame, L0: float, color) -> None:
    """Open circles at every jump of F (transitions.csv), at L0 - L and the force just before."""
    if not len(transitions):
        return
    j = transitions[transitions["kind"] == "jump_F"]
    before = pd.to_numeric(j["before"], errors="coerce")  # the column also holds mode names
    ax.plot(
        (1 - j["L_over_L0"].to_numpy(float)) * L0,
        before.to_numpy(float),
        "o",
        mfc="none",
        mec=color,
        ms=4,
        mew=0.8,
    )


@experiment
def force_curves(ctx: Context) -> dict:
    """F against L0 - L at R0 = 20, varying L0, R_in, v and t one at a time from the base.

    Parameters
    ----------
    ctx : Context
        Where and how to run.

    Returns
    -------
    dict
        {"name", "size", "files"}: the figure and tables written into OUT/<experiment>/.
    """
    return _force("force_curves", ctx, groups=True)


@experiment
def force_plastic(ctx: Context) -> dict:
    """F against L0 - L with the study's plasticity (softening), next to the same elastic shell.

    Parameters
    ----------
    ctx : Context
        Where and how to run.

    Returns
    -------
    dict
        {"name", "size", "files"}: the figure and tables written into OUT/<experiment>/.
    """
    return _force("force_plastic", ctx, groups=False)


def _release(name: str, ctx: Context) -> dict:
    from ..analysis.relaxation import analyze_release, energy_ratio, plot_recoil, plot_relaxation
    from ..model.scene import load_scene
    from ..run.folder import read_status
    from ..run.release import release_run

    entry = entry_of(name, ctx.size, ctx.factor)["release"]
    runs = run_points(name, ctx)
    s = SAMPLING[ctx.size]
    rows, panels = [], []
    for spec, d in runs:
        for at in entry["at"]:
            out = ctx.folder(name) / f"release_{d.name}_at{at:g}"
            if read_status(out)["status"] != "finished":
                dt = load_scene(d / "scene.toml").dynamics.dt
                release_run(
                    d,
                    at,
                    entry["time"],
                    out,
                    overwrite=True,
                    progress=False,
                    report_interval=max(1, round(s["release_report_dt"] / dt)),
                    trajectory_interval=max(1, round(s["release_frame_dt"] / dt)),
                )
            res = analyze_release(out)
            relax = pd.read_csv(out / "relax.csv")
            relax.insert(0, "at", at)
            relax.insert(0, "point", d.name)
            relax.insert(0, "label", spec.label)
            rows.append(relax)
            panels.append((f"{spec.label}, L/L0 = {at:g}", pd.read_csv(out / "report.csv"), res))
    fig, axes = plt.subplots(
        len(panels), 2, figsize=(9, 3.2 * len(panels)), constrained_layout=True, squeeze=False
    )
    for (label, df, res), (a1, a2) in zip(panels, axes):
        t = df["t_release"].to_numpy()
        plot_recoil(t, df["v_recoil"].to_numpy(), ax=a1)
        plot_relaxation(
            t, energy_ratio(df["E_total"].to_numpy()), res["fit"], res["steps"], res["untyings"], ax=a2
        )
        a1.set_title(f"{label}: recoil", fontsize=9)
        a2.set_title(f"{label}: relaxation", fontsize=9)
    fig.suptitle(f"{name} ({ctx.size})", fontsize=10)
    return _save(name, ctx, fig, {"": pd.concat(rows, ignore_index=True)})


@experiment
def release_elastic(ctx: Context) -> dict:
    """Release the elastic shell at L/L0 = at; recoil and E_tot/E_0 = a exp(-t/tau) + E_min.

    Parameters
    ----------
    ctx : Context
        Where and how to run.

    Returns
    -------
    dict
        {"name", "size", "files"}: the figure and tables written into OUT/<experiment>/.
    """
    return _release("release_elastic", ctx)


@experiment
def release_plastic(ctx: Context) -> dict:
    """The same with the study's plasticity (softening).

    Parameters
    ----------
    ctx : Context
        Where and how to run.

    Returns
    -------
    dict
        {"name", "size", "files"}: the figure and tables written into OUT/<experiment>/.
    """
    return _release("release_plastic", ctx)


#: Experiments in order of cost at the scaled size, cheapest first (shared runs counted once).
ORDER = (
    "release_elastic",
    "release_plastic",
    "force_plastic",
    "response_thin",
    "response_thick",
    "force_curves",
    "modemap_thin",
    "modemap_thick",
    "hardness",
)
assert set(ORDER) == set(EXPERIMENTS) == set(TABLE)


def run_experiment(
    name: str,
    size: str = "scaled",
    out: str | Path | None = None,
    *,
    client=None,
    scheduler: str | None = None,
    platform: str | None = None,
    publish: str | Path | None = None,
    pictures: bool = True,
    extra: dict | None = None,
    log=print,
    factor: float | None = None,
) -> dict:
    """Run, analyze and draw one experiment.

    Parameters
    ----------
    name : str
        The experiment (one of :data:`ORDER`).
    size : str, default "scaled"
        One of :data:`SIZES`.
    out : str or Path, optional
        The output root; default ``runs/reproduce/<size>``.
    client : dask.distributed.Client, optional
        The Dask client to run on.
    scheduler : str, optional
        A Dask scheduler address or file.
    platform : str, optional
        OpenMM platform for every point.
    publish : str or Path, optional
        Copy the figure and tables here.
    pictures : bool, default True
        Shell pictures in the response experiments.
    extra : dict, optional
        Dotted changes for every point.
    log : callable, default print
        Where progress lines go.
    factor : float, optional
        The scale factor of the similar size (default SIMILAR's).

    Returns
    -------
    dict
        {"name", "size", "files", "wall_s"}: the files written and the wall-clock seconds taken.

    Raises
    ------
    KeyError
        For an unknown experiment.
    """
    if name not in EXPERIMENTS:
        raise KeyError(f"unknown experiment {name!r}; known: {', '.join(ORDER)}")
    ctx = Context(
        size,
        Path(out or f"runs/reproduce/{size}"),
        client=client,
        scheduler=scheduler,
        platform=platform,
        extra=extra,
        pictures=pictures,
        log=log,
        factor=factor,
    )
    t0 = _time.time()
    result = EXPERIMENTS[name](ctx)
    result["wall_s"] = _time.time() - t0
    if publish is not None:
        dest = Path(publish)
        dest.mkdir(parents=True, exist_ok=True)
        for f in result["files"]:
            shutil.copy2(f, dest / f.name)
    return result


@contextmanager
def local_client():
    """A Dask client on a local cluster of one worker process (a context manager).

    One run at a time, using every core: what every experiment of one call shares, so the cluster
    starts once; client and cluster are closed on exit.

    Yields
    ------
    distributed.Client
        The client.
    """
    from distributed import Client, LocalCluster

    cluster = LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=":0")
    client = Client(cluster)
    try:
        yield client
    finally:
        client.close()
        cluster.close()
