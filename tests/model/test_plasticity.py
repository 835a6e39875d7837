"""The history-dependent plasticity ("permanent_set") against numpy and against the study's
reversible softening: the set rule, its energy, continuity of the forces across an update, a
permanent set after unloading, and checkpoint/resume keeping the set rest angles."""

from functools import partial

import numpy as np
import openmm
import pandas as pd
import pytest
from shells import TINY, scene

from omm_coreshell import Run, build_system, make_context
from omm_coreshell.model.lattice import angles_of
from omm_coreshell.model.plasticity import bend_force, permanent_set, set_bend_rest_angles
from omm_coreshell.run.drivers import PermanentSetReporter
from omm_coreshell.run.folder import REST_ANGLES_FILE, load_rest_angles, save_rest_angles
from omm_coreshell.run.release import build_release_system

YIELD = np.deg2rad(10.0)

# A small, thin shell that buckles between L/L0 = 0.9 and 0.85 (130 beads, ~1 s on the CPU platform).
# Its bending angles pass the yield angle under load; released from 0.85 and energy-minimised, the
# softening shell goes back to the cylinder (measured: E ~ 1e-9, angles within 1e-4 degrees),
# the permanent-set shell stays deformed (angles off by ~100 degrees).
small = partial(scene, TINY, core=None, **{"shell.plasticity": "permanent_set", "dynamics.seed": 3})


def deformed(built, seed=0):
    rng = np.random.default_rng(seed)
    x = built.positions.copy()
    x[:, 2] *= 0.7
    x[:, :2] *= (1 + 0.08 * np.sin(1.3 * x[:, 2]))[:, None]
    return x + rng.normal(scale=0.1, size=x.shape)


def test_set_rule_against_a_plain_loop():
    rng = np.random.default_rng(1)
    theta0 = rng.uniform(2.0, np.pi, 500)
    theta = np.clip(theta0 + rng.normal(scale=0.3, size=500), 0, np.pi)
    new = permanent_set(theta, theta0, YIELD)
    for th, t0, t1 in zip(theta, theta0, new):
        if th - t0 > YIELD:
            assert t1 == pytest.approx(th - YIELD, abs=1e-15)
        elif t0 - th > YIELD:
            assert t1 == pytest.approx(th + YIELD, abs=1e-15)
        else:
            assert t1 == t0
    assert np.all(np.abs(theta - new) <= YIELD + 1e-15)
    assert (new != theta0).sum() > 100  # the case exercises the set


@pytest.mark.parametrize("name", ["Reference", "CPU"])
def test_energy_and_force_continuity_across_an_update(name):
    """The OpenMM energy is kb (d^2/2 - max(0, |d| - d_y)^2/2) (numpy, arccos angles); after an
    update every |d| <= d_y so it is the plain harmonic sum about the new rest angles; and the forces
    do not change across the update (torque kb d_y on both sides), while the energy drops."""
    scene = small(**{"shell.excluded_volume": False})
    built = build_system(scene)
    x = deformed(built)
    kb = scene.shell.bending_stiffness
    ctx = make_context(built, name)
    ctx.setPositions(x)
    g = built.groups["bend"]
    u = x[built.lattice.angles[:, 0]] - x[built.lattice.angles[:, 1]]
    w = x[built.lattice.angles[:, 2]] - x[built.lattice.angles[:, 1]]
    theta = np.arccos(
        np.clip(np.sum(u * w, 1) / np.linalg.norm(u, axis=1) / np.linalg.norm(w, axis=1), -1, 1)
    )
    d = theta - built.rest_angles
    e_np = kb * (0.5 * d**2 - 0.5 * np.maximum(0, np.abs(d) - YIELD) ** 2)
    rtol = 1e-9 if name == "Reference" else 2e-4
    st = ctx.getState(getEnergy=True, getForces=True, groups={g})
    assert st.getPotentialEnergy()._value == pytest.approx(e_np.sum(), rel=rtol)
    f_before = st.getForces(asNumpy=True)._value
    assert (np.abs(d) > YIELD).sum() > 50

    updater = PermanentSetReporter(built)
    moved = updater.update(ctx, x)
    assert moved == (np.abs(d) > YIELD).sum()
    st = ctx.getState(getEnergy=True, getForces=True, groups={g})
    e_after = 0.5 * kb * ((theta - updater.theta0) ** 2).sum()
    assert st.getPotentialEnergy()._value == pytest.approx(e_after, rel=max(rtol, 1e-7))
    assert e_after < e_np.sum()
    f_after = st.getForces(asNumpy=True)._value
    scale = np.abs(f_before).max()
    assert np.abs(f_after - f_before).max() < (1e-6 if name == "Reference" else 1e-3) * scale


def test_rest_angle_file_keeps_current_and_previous(tmp_path):
    path = tmp_path / REST_ANGLES_FILE
    a, b = np.linspace(0, 1, 7), np.linspace(1, 2, 7)
    save_rest_angles(path, 10, a)
    save_rest_angles(path, 20, b)
    assert np.array_equal(load_rest_angles(path, 20), b)
    assert np.array_equal(load_rest_angles(path, 10), a)  # a kill between the two writes still resumes
    with pytest.raises(ValueError, match=r"steps \[10, 20\], none for the checkpoint's step 30"):
        load_rest_angles(path, 30)


def _relaxed(scene, positions, theta0):
    """Minimised energy and positions of the released shell (moving wall removed) with rest angles theta0."""
    built = build_release_system(scene)
    _, force = bend_force(built.system)
    set_bend_rest_angles(force, built.lattice.angles, theta0, np.arange(len(theta0)))
    ctx = openmm.Context(
        built.system, openmm.VerletIntegrator(0.001), openmm.Platform.getPlatformByName("Reference")
    )
    ctx.setPositions(positions)
    openmm.LocalEnergyMinimizer.minimize(ctx, 1e-4, 0)
    st = ctx.getState(getEnergy=True, getPositions=True)
    return st.getPotentialEnergy()._value, st.getPositions(asNumpy=True)._value


def test_permanent_set_stays_deformed_softening_returns(tmp_path):
    built = build_system(small())
    rest = built.rest_angles
    result = {}
    for kind in ("softening", "permanent_set"):
        scene = small(**{"shell.plasticity": kind})
        run = Run(scene, tmp_path / kind, progress=False)
        run.run()
        x = run.simulation.context.getState(getPositions=True).getPositions(asNumpy=True)._value
        loaded = np.abs(angles_of(x, built.lattice.angles) - rest).max()
        assert loaded > 2 * YIELD, f"{kind}: the load must pass the yield angle"
        theta0 = (
            rest
            if kind == "softening"
            else load_rest_angles(tmp_path / kind / REST_ANGLES_FILE, run.simulation.currentStep)
        )
        e, y = _relaxed(scene, x, theta0)
        result[kind] = (e, np.abs(angles_of(y, built.lattice.angles) - rest).max(), theta0)
    e_soft, dev_soft, _ = result["softening"]
    e_set, dev_set, theta0 = result["permanent_set"]
    # Softening is reversible: back to the undeformed cylinder.
    assert e_soft < 1e-5 and dev_soft < np.deg2rad(0.05)
    # Permanent set: rest angles moved beyond the yield angle, and the relaxed shell stays bent.
    assert np.abs(theta0 - rest).max() > YIELD
    assert dev_set > YIELD
    assert e_set > 1.0  # the set rest angles are incompatible with one another: residual stress


def test_resume_keeps_the_set_rest_angles(tmp_path):
    """A permanent_set run stopped at a checkpoint and resumed equals one straight run, rest angles
    included; the set had begun before the stop (so losing it would show)."""
    scene = small()
    a = Run(scene, tmp_path / "a", progress=False)
    a.run()
    b = tmp_path / "b"
    Run(scene, b, steps=2600, progress=False).run()
    mid = load_rest_angles(b / REST_ANGLES_FILE, 2600)
    rest = build_system(scene).rest_angles
    assert (mid != rest).sum() > 0
    Run(None, b, resume=True, progress=False).run()
    final = a.simulation.currentStep
    ta = load_rest_angles(tmp_path / "a" / REST_ANGLES_FILE, final)
    tb = load_rest_angles(b / REST_ANGLES_FILE, final)
    assert (ta != mid).sum() > 0  # the set went on after the stop
    assert np.abs(ta - tb).max() < 1e-9
    ra, rb = pd.read_csv(tmp_path / "a" / "report.csv"), pd.read_csv(b / "report.csv")
    assert list(ra.step) == list(rb.step)
    assert np.abs(ra.values - rb.values).max() < 1e-6
