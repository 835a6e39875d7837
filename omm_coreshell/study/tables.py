"""The study's tables: its scene, each size's sampling, and per experiment and size the changes.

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
into step intervals per scene by :func:`~omm_coreshell.study.scaling.intervals`.  ``full`` is the
study's parameters; ``scaled`` finishes within about an hour per experiment on 2 cores; ``tiny`` is
for the tests (nothing physical should be read from it).  ``similar`` is ``full`` with R0, t, the
gap and L0 of every point shrunk by one factor per experiment (:data:`SIMILAR`,
:func:`~omm_coreshell.study.scaling.similar_factor`), so the dimensionless groups that select the
modes are the study's, at a faster rate and to a shallower depth.  The scaling choices and their
measured cost are in docs/results.md.

The scene files of the study (``systems/exp*.toml`` and ``systems/sweeps/{modemap_thin,
modemap_thick,hardness}.toml``) hold these tables' full size: tests/study/test_tables.py checks
that they agree.  Reduced LJ units.
"""

from __future__ import annotations

import math

from ..model.schema import GAP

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
