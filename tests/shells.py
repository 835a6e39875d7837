"""Shared test shells: a small scene that reaches every term, and a deformed configuration of it."""

import numpy as np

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
