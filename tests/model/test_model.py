"""The model's pieces on their own: the piecewise yield, a scene gets only the physics it asks
for, and the numerical extremes (straight angles, the stiffest and thinnest shells, core contact)."""

from types import SimpleNamespace

import numpy as np
import openmm
import pytest
import reference as ref

from omm_coreshell import build_system, make_context, scene_from_dict
from omm_coreshell.model.forces import _bending_force, bending_expression


def one_angle_energy(plasticity, theta, theta0=np.pi * 0.8, kb=100.0, yield_deg=10.0):
    """CustomAngleForce energy of one triple at angle theta, on the Reference platform."""
    system = openmm.System()
    for _ in range(3):
        system.addParticle(1.0)
    f = openmm.CustomAngleForce(bending_expression(plasticity))
    f.addGlobalParameter("shell_kb", kb)
    if plasticity != "none":
        f.addGlobalParameter("shell_yield", np.deg2rad(yield_deg))
    f.addPerAngleParameter("theta0")
    f.addAngle(0, 1, 2, [theta0])
    system.addForce(f)
    ctx = openmm.Context(
        system, openmm.VerletIntegrator(1e-3), openmm.Platform.getPlatformByName("Reference")
    )
    out = []
    for th in np.atleast_1d(theta):
        ctx.setPositions([[1, 0, 0], [0, 0, 0], [np.cos(th), np.sin(th), 0]])
        out.append(ctx.getState(getEnergy=True).getPotentialEnergy()._value)
    return np.array(out)


@pytest.mark.parametrize("side", [1, -1])
def test_yield_continuity_and_halved_stiffness(side):
    theta0, kb, dy = np.pi * 0.8, 100.0, np.deg2rad(10.0)  # theta0 + 3 dy stays below pi
    h = 1e-4
    at = theta0 + side * dy
    e = one_angle_energy("softening", [at - h, at, at + h], theta0, kb)
    # continuous energy, and the one-sided slopes agree (continuous torque = kb dy)
    assert e[1] == pytest.approx(kb * dy**2 / 2, rel=1e-9)
    left, right = (e[1] - e[0]) / h, (e[2] - e[1]) / h
    assert left == pytest.approx(right, rel=2e-3) and abs(left) == pytest.approx(kb * dy, rel=2e-3)
    # the curvature: kb inside the yield, kb/2 beyond it
    for centre, expected in ((theta0 + side * dy / 2, kb), (theta0 + side * 2 * dy, kb / 2)):
        e3 = one_angle_energy("softening", [centre - 1e-3, centre, centre + 1e-3], theta0, kb)
        assert (e3[0] - 2 * e3[1] + e3[2]) / 1e-6 == pytest.approx(expected, rel=1e-4)
    # and the formula of docs/model.md beyond yield
    far = theta0 + side * 3 * dy
    u = 2 * dy
    assert one_angle_energy("softening", far, theta0, kb)[0] == pytest.approx(
        kb * dy**2 / 2 + kb * dy * u + (kb / 2) * u**2 / 2, rel=1e-9
    )


def test_scene_gets_only_the_physics_it_asks_for():
    bare = build_system(
        scene_from_dict(
            {
                "shell": {"R0": 4.0, "L0": 8.0, "excluded_volume": False},
                "run": {"steps": 10, "forces": "custom"},
            }
        )
    )
    names = {bare.system.getForce(i).getName() for i in range(bare.system.getNumForces())}
    assert names == {"stretch", "bend"}
    bend = next(
        bare.system.getForce(i)
        for i in range(bare.system.getNumForces())
        if bare.system.getForce(i).getName() == "bend"
    )
    assert "max" not in bend.getEnergyFunction() and bend.getNumGlobalParameters() == 1
    full = build_system(
        scene_from_dict(
            {
                "shell": {"R0": 4.0, "L0": 8.0, "plasticity": "softening"},
                "core": {"R_in": 3.0},
                "walls": {"v": -0.1, "ends": "clamped"},
            }
        )
    )
    names = [full.system.getForce(i).getName() for i in range(full.system.getNumForces())]
    assert names == ["stretch", "bend", "wca", "core", "wall_fixed", "wall_moving", "clamp"]
    groups = [full.system.getForce(i).getForceGroup() for i in range(full.system.getNumForces())]
    assert len(set(groups)) == len(groups)


def straight_triple_forces(delta, kb=1e5, platform="Reference", precision=None):
    """Forces on a triple bent by delta from straight, theta0 = pi - 0.05 (a helix of R0 = 20), by the
    bending force the builder makes for a scene on ``platform`` (the atan2 CustomCompoundBondForce on
    GPU platforms, the CustomAngleForce on Reference and CPU)."""
    system = openmm.System()
    for _ in range(3):
        system.addParticle(1.0)
    scene = SimpleNamespace(shell=SimpleNamespace(plasticity="none"), run=SimpleNamespace(platform=platform))
    system.addForce(_bending_force(scene, [[0, 1, 2]], [np.pi - 0.05], {"shell_kb": kb}))
    props = {"Precision": precision} if precision else {}
    ctx = openmm.Context(
        system, openmm.VerletIntegrator(1e-3), openmm.Platform.getPlatformByName(platform), props
    )
    theta = np.pi - delta
    x = np.array([[-1.0, 0, 0], [0, 0, 0], [-np.cos(theta), np.sin(theta), 0]]) + [10.0, 3.0, 40.0]
    ctx.setPositions(x)
    return ctx.getState(getForces=True).getForces(asNumpy=True)._value, x


@pytest.mark.parametrize("delta", [0.1, 1e-2, 1e-3, 1e-4, 1e-5, 1e-6])
def test_angles_near_pi_have_correct_forces(delta, platform):
    """Near a straight line (every helical line of a compressed shell goes there) the force on the
    end bead is the analytic kb (theta - theta0) / |r| perpendicular to the bond.

    The tolerance is an error of theta, measured (scripts/bench_straight_bend.py): Reference and CPU
    compute the CustomAngleForce in double (exact to 1e-6 rad from pi; a tenth of the force at 1e-7);
    on GPU platforms the bending is the atan2 form (their angle kernels read theta within 3e-4 rad
    of pi as pi in single and mixed precision), exact to ~2e-7 rad in single and mixed (1e-6 here:
    the float32 rounding of the positions at y = 3 adds ~1e-7) and to ~1e-13 in double."""
    name, precision = platform
    theta_error = {None: 1e-10, "double": 1e-10}.get(precision, 1e-6)
    kb = 1e5
    f, x = straight_triple_forces(delta, kb, name, precision)
    expected = kb * abs((np.pi - delta) - (np.pi - 0.05))  # |dE/dtheta| / |r| with |r| = 1
    assert abs(np.linalg.norm(f[2]) - expected) <= kb * theta_error
    assert np.abs(f.sum(axis=0)).max() <= 2 * kb * theta_error + 1e-6 * expected  # no net force


def test_exactly_straight_angle_is_finite():
    f, _ = straight_triple_forces(0.0)
    assert np.isfinite(f).all()


def test_stiffest_and_thinnest_shells_forces_match_numpy():
    """kb ~ 1e5 with ks = 2e5 (t = 2.3) and t = 0.02 (kb ~ 7.5): energies equal the numpy formulas
    at a deformed configuration, on CPU as on Reference."""
    for t in (2.3, 0.02):
        built = build_system(
            scene_from_dict(
                {"shell": {"R0": 5.0, "L0": 8.0, "t": t, "excluded_volume": False}, "run": {"steps": 1}}
            )
        )
        rng = np.random.default_rng(4)
        x = built.positions + rng.normal(scale=0.05, size=built.positions.shape)
        e_np = ref.bend_energy(
            x, built.lattice.angles, built.rest_angles, built.scene.shell.bending_stiffness
        ).sum()
        for name in ("Reference", "CPU"):
            ctx = make_context(built, name)
            ctx.setPositions(x)
            e = ctx.getState(getEnergy=True, groups={built.groups["bend"]}).getPotentialEnergy()._value
            assert e == pytest.approx(e_np, rel=1e-9), (t, name)


def test_core_contact_force_is_radial_and_correct():
    """A bead pressed into the core wall feels the WCA force along the outward radius."""
    built = build_system(
        scene_from_dict(
            {
                "shell": {"R0": 5.0, "L0": 8.0, "excluded_volume": False},
                "core": {"R_in": 4.0},
                "run": {"steps": 1},
            }
        )
    )
    x = built.positions.copy()
    k = 40
    phi = np.arctan2(x[k, 1], x[k, 0])
    for d in (0.55, 0.5, 0.45, 0.4):  # from the edge of the range to deep contact
        x[k, :2] = (4.0 + d) * np.array([np.cos(phi), np.sin(phi)])
        for name in ("Reference", "CPU"):
            ctx = make_context(built, name)
            ctx.setPositions(x)
            f = ctx.getState(getForces=True, groups={built.groups["core"]}).getForces(asNumpy=True)._value
            s6 = (0.5 / d) ** 6
            magnitude = 24 * (2 * s6**2 - s6) / d
            assert f[k, :2] == pytest.approx(magnitude * np.array([np.cos(phi), np.sin(phi)]), rel=1e-6)
            assert np.abs(np.delete(f, k, axis=0)).max() == 0


def test_stiffest_shell_is_stable_at_the_default_time_step():
    """t = 2.3 (kb ~ 1e5, ks = 2e5) at dt = 5e-4: 4000 steps of Langevin dynamics at T* = 0.01 hold the
    temperature near the thermostat's (a blow-up gives orders of magnitude more)."""
    built = build_system(
        scene_from_dict(
            {
                "shell": {"R0": 5.0, "L0": 10.0, "t": 2.3},
                "run": {"steps": 1},
                "dynamics": {"temperature": 0.01},
            }
        )
    )
    ctx = make_context(built, "CPU")
    ctx.getIntegrator().step(4000)
    temps = []
    for _ in range(10):
        ctx.getIntegrator().step(100)
        temps.append(2 * ctx.getState(getEnergy=True).getKineticEnergy()._value / (3 * built.lattice.n_beads))
    assert np.mean(temps) == pytest.approx(0.01, rel=0.25)
