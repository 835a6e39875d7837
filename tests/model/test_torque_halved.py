"""plasticity = "torque_halved" (docs/model.md's second reading of "kb halved beyond a yield angle"):
the torque is -kb d below the yield angle and -(kb/2) d beyond (a step of the torque, not of its
slope), the energy its integral, kb d^2/2 inside and kb (d^2 + d_y^2)/4 beyond.  Checked against
a numpy computation (tests/reference.py) and a central finite difference, on both branches, for
OpenMM's Custom force and for the force the scene builds (the compiled one where it is built)."""

import numpy as np
import openmm
import pytest
import reference as ref

from omm_coreshell import build_system, make_context, scene_from_dict
from omm_coreshell.analysis.energy_map import bend_energy_of
from omm_coreshell.model.forces import bending_expression
from omm_coreshell.validation import lammps_model

KB, DY = 100.0, np.deg2rad(10.0)
THETA0 = 0.8 * np.pi  # theta0 + 3 dy stays below pi


def closed_energy(d):
    """The integral of the torque: kb d^2/2 for |d| <= d_y, kb d_y^2/2 + (kb/4)(d^2 - d_y^2) beyond."""
    d = np.abs(np.asarray(d, float))
    return np.where(d <= DY, 0.5 * KB * d**2, 0.5 * KB * DY**2 + 0.25 * KB * (d**2 - DY**2))


def closed_torque(d):
    """dE/dd: kb d inside the yield, (kb/2) d beyond."""
    d = np.asarray(d, float)
    return np.where(np.abs(d) <= DY, KB * d, 0.5 * KB * d)


def one_angle(theta, expression=None):
    """(energy, forces shape=(3, 3)) of one CustomAngleForce triple at angle theta (Reference)."""
    system = openmm.System()
    for _ in range(3):
        system.addParticle(1.0)
    f = openmm.CustomAngleForce(expression or bending_expression("torque_halved"))
    f.addGlobalParameter("shell_kb", KB)
    f.addGlobalParameter("shell_yield", DY)
    f.addPerAngleParameter("theta0")
    f.addAngle(0, 1, 2, [THETA0])
    system.addForce(f)
    ctx = openmm.Context(
        system, openmm.VerletIntegrator(1e-3), openmm.Platform.getPlatformByName("Reference")
    )
    ctx.setPositions([[1, 0, 0], [0, 0, 0], [np.cos(theta), np.sin(theta), 0]])
    st = ctx.getState(getEnergy=True, getForces=True)
    return st.getPotentialEnergy()._value, st.getForces(asNumpy=True)._value


@pytest.mark.parametrize("d", [0.3 * DY, -0.7 * DY, 1.5 * DY, -2.5 * DY])
def test_energy_and_torque_on_both_branches(d):
    """Energy against the closed form; the force on the third bead is the torque over the arm
    (|x3 - x2| = 1): -dE/dtheta along the tangent."""
    e, f = one_angle(THETA0 + d)
    assert e == pytest.approx(float(closed_energy(d)), rel=1e-12)
    tangent = np.array([-np.sin(THETA0 + d), np.cos(THETA0 + d), 0.0])
    assert f[2] @ tangent == pytest.approx(-float(closed_torque(d)), rel=1e-9)
    assert np.abs(f.sum(axis=0)).max() < 1e-9 * KB  # no net force
    # a central difference of the energy gives the same torque
    h = 1e-6
    fd = (one_angle(THETA0 + d + h)[0] - one_angle(THETA0 + d - h)[0]) / (2 * h)
    assert fd == pytest.approx(float(closed_torque(d)), rel=1e-6)


@pytest.mark.parametrize("side", [1, -1])
def test_the_torque_steps_and_the_energy_does_not(side):
    """At |d| = d_y the energy is continuous and the torque falls from kb d_y to kb d_y / 2
    (softening keeps it continuous there)."""
    at, h = THETA0 + side * DY, 1e-7
    below, above = one_angle(at - side * h)[0], one_angle(at + side * h)[0]
    assert below == pytest.approx(above, rel=1e-5)
    assert below == pytest.approx(0.5 * KB * DY**2, rel=1e-5)
    t_in = one_angle(at - side * 1e-4)[1][2] @ np.array([-np.sin(at), np.cos(at), 0.0])
    t_out = one_angle(at + side * 1e-4)[1][2] @ np.array([-np.sin(at), np.cos(at), 0.0])
    assert abs(t_in) == pytest.approx(KB * DY, rel=1e-3)
    assert abs(t_out) == pytest.approx(0.5 * KB * DY, rel=1e-3)


def test_numpy_references_agree():
    """tests/reference.py and analysis.energy_map (the per-bead energies of the analysis) give the
    closed form on both branches."""
    d = np.linspace(-3 * DY, 3 * DY, 61)
    theta = THETA0 + d
    assert np.allclose(
        bend_energy_of(theta, np.full_like(theta, THETA0), KB, "torque_halved", DY), closed_energy(d)
    )
    x = np.array([[[1, 0, 0], [0, 0, 0], [np.cos(t), np.sin(t), 0]] for t in theta]).reshape(-1, 3)
    triples = np.arange(3 * len(theta)).reshape(-1, 3)
    e_ref = ref.bend_energy(x, triples, np.full(len(theta), THETA0), KB, "torque_halved", DY)
    assert np.allclose(e_ref, closed_energy(d), rtol=1e-9, atol=1e-12)


def _shell(forces):
    return build_system(
        scene_from_dict(
            {
                "shell": {"R0": 3.0, "L0": 5.0, "kb": 80.0, "ks": 2e3, "plasticity": "torque_halved"},
                "run": {"steps": 1, "forces": forces},
            }
        )
    )


@pytest.mark.parametrize("forces", ["custom", "auto"])
def test_a_deformed_shell_against_numpy(forces):
    """A whole shell deformed so that angles sit on both branches: the bend group's energy equals
    the numpy sum and its forces a central difference of the numpy energy (Reference platform);
    "auto" is the compiled force where it is built."""
    built = _shell(forces)
    rng = np.random.default_rng(7)
    x = built.positions + rng.normal(scale=0.12, size=built.positions.shape)
    lat, t0 = built.lattice, built.rest_angles
    d = np.abs(ref.angle(x, lat.angles) - t0)
    assert (d > DY).sum() > 10 and (d < DY).sum() > 10  # both branches are exercised

    def energy(y):
        return ref.bend_energy(y, lat.angles, t0, 80.0, "torque_halved", DY).sum()

    ctx = make_context(built, "Reference")
    ctx.setPositions(x)
    st = ctx.getState(getEnergy=True, getForces=True, groups={built.groups["bend"]})
    assert st.getPotentialEnergy()._value == pytest.approx(energy(x), rel=1e-9)
    f = st.getForces(asNumpy=True)._value
    h = 1e-6
    for k in rng.choice(len(x), 12, replace=False):
        for c in range(3):
            xp, xm = x.copy(), x.copy()
            xp[k, c] += h
            xm[k, c] -= h
            fd = -(energy(xp) - energy(xm)) / (2 * h)
            assert f[k, c] == pytest.approx(fd, rel=1e-4, abs=1e-4 * np.abs(f).max())


def test_lammps_table_is_the_torque_halved_energy():
    """The LAMMPS angle table for torque_halved: E the closed form, F = -dE/dtheta per degree."""
    rows = np.loadtxt(lammps_model.bend_table(2.9, KB, DY, 1801, "torque_halved").splitlines()[2:])
    d = np.deg2rad(rows[:, 1]) - 2.9
    assert np.allclose(rows[:, 2], closed_energy(d), rtol=1e-12, atol=1e-9)
    assert np.allclose(rows[:, 3], -closed_torque(d) * np.pi / 180, rtol=1e-12, atol=1e-12)
