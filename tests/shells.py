"""The tests' shells, in one place: small scenes as tables, a scene from them with changes, and a
deformed configuration.

- ``BASE``: 400 beads (R0 = 4, L0 = 8) with a core, walls and the softening bend: every term;
- ``SMALL``: R0 = 4, L0 = 10 with a core, compressed slowly to L/L0 = 0.97, written often: runs,
  resumes and checkpoints;
- ``TINY``: 130 beads (R0 = 2, L0 = 8) with a core, soft (ks = 2e3, kb = 50), compressed fast to
  L/L0 = 0.85 in about 1 s: it buckles between 0.9 and 0.85 (releases, the permanent set);
- ``THIN``: the study's thin shell (t = 0.23) at R0 = 4, L0 = 20 (600 beads) over a core with a
  1-sigma gap, compressed at v = -0.2 to L/L0 = 0.94 (12,000 steps, 11 frames): it buckles into
  diamonds near L/L0 = 0.955.  Run once per test run: the ``thin_compression`` fixture
  (conftest.py);
- ``ELASTIC``: R0 = 5, L0 = 16, elastic, no excluded volume, at T = 0 (mechanics against theory).

A test module takes one and changes what it needs: ``scene(SMALL, **{"run.steps": 1000})``.
"""

import numpy as np

from omm_coreshell import replace, scene_from_dict

BASE = {
    "shell": {
        "R0": 4.0,
        "L0": 8.0,
        "ks": 2e3,
        "kb": 50.0,
        "plasticity": "softening",
        "excluded_volume": True,
    },
    "core": {"R_in": 3.0},
    "walls": {"v": -0.01, "target": 0.9},
    "dynamics": {"temperature": 0.0},
}

SMALL = {
    "shell": {"R0": 4.0, "L0": 10.0, "plasticity": "softening"},
    "core": {"R_in": 3.0},
    "walls": {"v": -0.05, "target": 0.97},
    "run": {"report_interval": 50, "trajectory_interval": 200, "checkpoint_interval": 300},
}

TINY = {
    "shell": {"R0": 2.0, "L0": 8.0, "ks": 2e3, "kb": 50.0, "plasticity": "softening"},
    "core": {"R_in": 1.0},
    "walls": {"v": -0.2, "target": 0.85},
    "dynamics": {"temperature": 0.001, "dt": 0.002, "friction": 1.0, "seed": 5},
    "run": {
        "platform": "CPU",
        "report_interval": 100,
        "trajectory_interval": 500,
        "checkpoint_interval": 1000,
    },
}

THIN = {
    "shell": {"R0": 4.0, "L0": 20.0, "t": 0.23},
    "core": {"R_in": 3.0},
    "walls": {"v": -0.2, "target": 0.94},
    "dynamics": {"temperature": 0.01, "dt": 0.0005, "seed": 3},
    "run": {
        "platform": "CPU",
        "threads": 1,
        "report_interval": 100,
        "trajectory_interval": 1000,
        "checkpoint_interval": 100000,
    },
}

ELASTIC = {
    "shell": {"R0": 5.0, "L0": 16.0, "t": 0.23, "excluded_volume": False},
    "walls": {"v": -0.05, "target": 0.95},
    "dynamics": {"temperature": 0.0},
}


def scene(tables, **changes):
    """The validated scene of ``tables`` with ``changes`` (omm_coreshell.replace's keys)."""
    s = scene_from_dict(tables)
    return replace(s, **changes) if changes else s


def deformed(built, seed=0, squeeze=0.6, noise=0.12):
    """Axially squeezed (non-bonded beads within the WCA range), noisy, bent configuration."""
    rng = np.random.default_rng(seed)
    x = built.positions.copy()
    x[:, 2] *= squeeze
    x[:, :2] *= (1 + 0.05 * np.sin(x[:, 2]))[:, None]
    return x + rng.normal(scale=noise, size=x.shape)


_BUILT_ON = {}


def built_on(built, platform):
    """``built``, or its scene built for ``platform`` where ``built``'s forces are not the right ones
    there (make_context refuses those: the compiled force, or a CustomAngleForce bending, on a GPU)."""
    from omm_coreshell import build_system
    from omm_coreshell.model.forces import platform_mismatch
    from omm_coreshell.run.platform import on_platform

    if platform_mismatch(built, platform) is None:
        return built
    key = (built.scene, platform)
    if key not in _BUILT_ON:
        _BUILT_ON[key] = build_system(on_platform(built.scene, platform))
    return _BUILT_ON[key]
