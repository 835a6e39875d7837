"""The adaptive protocol: it holds the wall at an event and resumes its speed once the thermostat has
taken the released energy out, after the time Langevin damping predicts."""

import math

import numpy as np
import pytest

from omm_coreshell import build_system, scene_from_dict
from omm_coreshell.run.adaptive import RESUME_SIGMAS, AdaptiveSettings, AdaptiveWall
from omm_coreshell.run.platform import kelvin, make_context

SCENE = {
    "shell": {"R0": 4.0, "L0": 8.0, "t": 0.46, "excluded_volume": False},
    "walls": {"v": -0.05, "target": 0.9},
    "dynamics": {"temperature": 0.01, "friction": 1.0},
    "run": {"platform": "Reference"},
}


def _wall(built, control=200):
    d = built.scene.dynamics
    n = built.lattice.n_beads
    settings = AdaptiveSettings(
        v=built.scene.walls.v,
        update_interval=10,
        control_interval=control,
        temperature=d.temperature,
        friction=d.friction,
        mass=n * d.mass,
        n_beads=n,
        dt=d.dt,
    )
    return AdaptiveWall(settings, built.wall_z0[1], built.wall_length, built.groups)


def _run(ctx, wall, steps, start, rows, inject_at=None):
    integrator = ctx.getIntegrator()
    for step in range(start + 10, start + steps + 1, 10):
        integrator.step(10)
        if step == inject_at:  # the synthetic event: the shell's kinetic energy at 100 T at once
            ctx.setVelocitiesToTemperature(kelvin(100 * ctx_temperature(wall)), 7)
        wall.chunk_done(ctx, step)
        if step % wall.settings.control_interval == 0:
            rows.append((step, wall.L, wall.control.mode, wall.control.kinetic_sigmas))
    return start + steps


def ctx_temperature(wall):
    return wall.settings.temperature


def test_holds_at_a_synthetic_event_for_the_damping_time_then_resumes_its_speed():
    """Velocities drawn at 100 T on the elastic branch: at the next control point the wall holds.
    The excess energy, shared half and half between kinetic and potential, decays as exp(-gamma t)
    (Langevin damping of underdamped modes), so the kinetic excess, 0.75 N 99 T at first, falls to
    RESUME_SIGMAS thermal spreads sqrt(1.5 N) T after t = ln(0.75 N 99 / (sqrt(1.5 N) RESUME_SIGMAS)) / gamma;
    the wall then moves again at walls.v."""
    built = build_system(scene_from_dict(SCENE))
    ctx = make_context(built)
    wall = _wall(built)
    wall.apply(ctx)
    rows = []
    step = _run(ctx, wall, 8000, 0, rows)
    assert all(mode == "load" for _, _, mode, _ in rows)  # elastic loading at full speed
    L_before = wall.L
    step = _run(ctx, wall, 20000, step, rows, inject_at=8200)
    modes = [mode for s, _, mode, _ in rows if s > 8000]
    assert modes[0] == "hold"  # at once
    k = modes.index("load")
    assert "hold" not in modes[k:]
    dt = built.scene.dynamics.dt
    held = wall.control.held
    n, gamma = built.lattice.n_beads, built.scene.dynamics.friction
    predicted = math.log(0.75 * n * 99 / (math.sqrt(1.5 * n) * RESUME_SIGMAS)) / gamma
    assert held == pytest.approx(predicted, abs=0.5)  # measured: 6.20 against 6.17 tau
    assert wall.control.holds == 1
    # the wall stood still while held (the chunk after the injection moved at v) ...
    held_rows = [L for s, L, mode, _ in rows if s > 8200 and mode == "hold"]
    assert np.ptp(held_rows) == pytest.approx(0.0, abs=1e-12)
    assert held_rows[0] == pytest.approx(L_before + built.scene.walls.v * 200 * dt)
    # ... and moves at walls.v again after
    after = [(s, L) for s, L, mode, _ in rows if s > 8000][k:]
    (s0, L0), (s1, L1) = after[1], after[-1]
    assert (L1 - L0) / ((s1 - s0) * dt) == pytest.approx(built.scene.walls.v, rel=1e-9)
