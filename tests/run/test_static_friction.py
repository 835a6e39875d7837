"""Coulomb friction in the quasistatic protocol (run/static_friction.py), against a closed form and the
protocol's own contract.

- A bead pressed on the core by a known normal force N and dragged along the axis through a spring
  of stiffness k by the moving wall: it sticks (the spring's force k |u| on the wall, u the wall's
  travel) until k |u| = mu N, then slides with the spring's force held at mu N, dissipating mu N per
  unit of slip.  Closed form: F(u) = min(k |u|, mu N), W(u) = mu N (|u| - mu N / k) beyond the
  threshold.
- With mu = 0 the friction term is exactly zero (the frictionless protocol is untouched).
- A shell compressed quasistatically with friction on the walls and the core (which it does not reach
  by L/L0 = 0.975; the bead above is the core's test): report.csv's W_friction grows, every row is in
  equilibrium with the friction included (the walls' imbalance less the core's axial friction within
  the tolerance), and a run stopped and resumed equals a straight one.
"""

import numpy as np
import openmm
import pandas as pd
import pytest

from omm_coreshell import Run, replace, scene_from_dict
from omm_coreshell.run.quasistatic import Quasistatic, QuasistaticSettings
from omm_coreshell.run.static_friction import SLIP, StaticFriction

R, N, K, MU = 5.0, 10.0, 100.0, 0.3
GROUPS = {"core": 3, "wall_moving": 5}


def _bead_context():
    """One bead at radius R, pulled inward by N and held by a stiff core (group "core"), tied along z
    to the moving wall's position by a spring K (group "wall_moving")."""
    system = openmm.System()
    system.addParticle(1.0)
    pull = openmm.CustomExternalForce(f"{N}*sqrt(x*x+y*y)")
    core = openmm.CustomExternalForce(f"0.5*1e6*(sqrt(x*x+y*y)-{R})^2")
    spring = openmm.CustomExternalForce(f"0.5*{K}*(z-wall_moving_z)^2")
    spring.addGlobalParameter("wall_moving_z", 0.0)
    for force, group in ((pull, 0), (core, GROUPS["core"]), (spring, GROUPS["wall_moving"])):
        force.addParticle(0, [])
        force.setForceGroup(group)
        system.addForce(force)
    platform = openmm.Platform.getPlatformByName("Reference")
    context = openmm.Context(system, openmm.VerletIntegrator(1e-3), platform)
    context.setPositions([openmm.Vec3(R, 0.0, 0.0)])
    return context


def _drag(mu, travel=0.1, increment=0.002):
    settings = QuasistaticSettings(tolerance=1e-9, increment=increment, imperfection_size=0.0)
    friction = StaticFriction(core=mu, wall=0.0, groups=GROUPS)
    q = Quasistatic(_bead_context(), settings, lambda z: z, GROUPS, direction=-1.0, friction=friction)
    q.start()
    rows = []
    while q.L > -travel + 1e-12:
        rows.append(q.advance())
    return q, rows


def test_a_dragged_bead_sticks_then_slides_as_coulomb_says():
    q, rows = _drag(MU)
    u = -np.array([r.L for r in rows])
    F = np.array([r.F_wall for r in rows])
    limit = MU * N
    creep = SLIP * K  # a stuck bead gives way by at most SLIP per increment
    expected = np.minimum(K * u, limit)
    assert np.all(np.abs(np.abs(F) - expected) <= creep * np.arange(1, len(u) + 1) + 1e-6)
    sliding = u > limit / K + 0.01
    assert sliding.sum() >= 10
    W = np.array([r.friction_work for r in rows])
    assert W[u < limit / K - 0.002].max() <= len(u) * limit * SLIP  # sticking dissipates (almost) nothing
    assert W[sliding] == pytest.approx(limit * (u[sliding] - limit / K), abs=len(u) * limit * SLIP)
    # the core's friction carries the spring's pull: the bead's axial balance
    assert np.abs(np.array([r.friction_core_z for r in rows]) - F)[sliding].max() <= 1e-6
    assert q.events == []  # steady sliding is no snap


def test_zero_coefficient_is_no_term():
    inc = StaticFriction(core=0.0, wall=0.0, groups=GROUPS).start(_bead_context())
    e, f = inc.term(np.array([[R, 0.3, -0.2]]))
    assert e == 0.0 and not f.any()


SMALL = {
    "shell": {"R0": 4.0, "L0": 10.0},
    "core": {"R_in": 3.4, "friction": 0.5},
    "walls": {"v": -0.05, "target": 0.975, "protocol": "quasistatic", "increment": 0.002, "friction": 0.3},
    "dynamics": {"temperature": 0.0},
    "run": {"report_interval": 10, "trajectory_interval": 20, "checkpoint_interval": 10},
}


def test_a_quasistatic_shell_with_friction_is_in_balance_and_resumes_exactly(tmp_path):
    scene = scene_from_dict(SMALL)
    a = Run(scene, tmp_path / "a", progress=False).run()
    ra = pd.read_csv(a / "report.csv")
    assert {"W_friction", "F_friction_core", "residual_force"} <= set(ra.columns)
    assert ra.W_friction.iloc[-1] > 0 and ra.W_friction.is_monotonic_increasing
    tol = scene.walls.quasistatic["force_tolerance"] * np.sqrt(scene.shell.n_beads)
    assert np.all(np.abs(ra.F_wall - ra.F_wall_fixed - ra.F_friction_core) <= tol + 1e-9 * ra.F_wall.abs())
    b = tmp_path / "b"
    n = len(ra)
    Run(replace(scene, **{"run.steps": 10 * (n // 2)}), b, progress=False).run()
    Run(None, b, resume=True, steps=10 * (n - 1), progress=False).run()
    rb = pd.read_csv(b / "report.csv")
    assert np.array_equal(ra.values, rb.values)
