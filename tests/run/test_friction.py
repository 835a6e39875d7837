"""Coulomb friction with the core and the walls (core.friction, walls.friction; the ShellIntegrator).

- A bead pressed on the core by a known normal force N (a constant inward pull that the core's WCA
  wall balances) slides and stops as Coulomb's law says: deceleration mu N / m, stopping distance
  v0^2 m / (2 mu N), dissipating mu N times the distance (its kinetic energy); pulled along the axis
  below mu N it does not move by a bit (T = 0) and dissipates nothing, above it accelerates at
  (F - mu N) / m; the same with the core as a Custom
  force (run.forces = "custom"), whose parameters the integrator reads by the same names.
- A shell thrown onto the core at T = 0 without Langevin friction keeps E_potential + E_kinetic +
  W_friction (the energy balance), within the scheme's own fluctuation of E without friction.
- Friction on but no bead in contact: the trajectory is bitwise the frictionless one; a scene with
  the coefficients at 0 has the frictionless integrator and report.csv columns.
- The results (trajectory, W_friction, F_friction_core) are bitwise the same on 1 and 2 threads.
- A run stopped and resumed from its checkpoint writes report.csv exactly as a straight run (the
  friction's columns included); a resume from state.xml continues W_friction.
- Bad coefficients (negative, NaN, inf) and friction on a GPU platform are refused with the key named.
"""

import math

import numpy as np
import openmm
import pandas as pd
import pytest

from omm_coreshell import Run, build_system, replace, scene_from_dict
from omm_coreshell.model import plugin
from omm_coreshell.model.scene import SceneError
from omm_coreshell.run.platform import make_integrator
from omm_coreshell.run.restart import PortableResumeWarning, StateCompanion, restore
from omm_coreshell.run.sampling import COLUMNS, FRICTION_COLUMNS

pytestmark = pytest.mark.skipif(not plugin.AVAILABLE, reason=plugin.REASON or "plugin unavailable")

R, EPS, SIGMA, MASS = 5.0, 1.0, 0.5, 2.0
SMALL = {
    "shell": {"R0": 4.0, "L0": 10.0, "plasticity": "softening"},
    "core": {"R_in": 3.0, "friction": 0.3},
    "walls": {"v": -0.05, "target": 0.97, "friction": 0.2},
    "run": {"report_interval": 50, "trajectory_interval": 200, "checkpoint_interval": 300},
}


def _push(d):
    q = (SIGMA / d) ** 6
    return 24 * EPS * q * (2 * q - 1) / d


def _gap(n):
    """The gap at which the core's WCA wall pushes n (bisection; the push falls with the gap)."""
    lo, hi = 0.5 * SIGMA, 2 ** (1 / 6) * SIGMA
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if _push(mid) > n else (lo, mid)
    return 0.5 * (lo + hi)


def _bead(normal, pull, mu, dt, custom=False):
    """One bead on the core, pressed by ``normal``, pulled along z by ``pull``; its Context."""
    system = openmm.System()
    system.addParticle(MASS)
    params = {"core_radius": R, "core_eps": EPS, "core_sigma": SIGMA}
    if custom:
        core = openmm.CustomExternalForce(
            "step(2^(1/6)*core_sigma - d)*core_eps*(4*s6*(s6 - 1) + 1); s6 = (core_sigma/d)^6;"
            " d = sqrt(x*x + y*y) - core_radius"
        )
        for name, value in params.items():
            core.addGlobalParameter(name, value)
        core.addParticle(0, [])
    else:
        core = plugin.make_force("core", [[0]], parameters=params)
    system.addForce(core)
    press = openmm.CustomExternalForce("fn*sqrt(x*x + y*y) - fz*z")
    press.addGlobalParameter("fn", normal)
    press.addGlobalParameter("fz", pull)
    press.addParticle(0, [])
    system.addForce(press)
    integrator = plugin.make_integrator(0.0, 0.0, dt, 1)
    integrator.setCoreFriction(mu)
    context = openmm.Context(system, integrator, openmm.Platform.getPlatformByName("Reference"))
    context.setPositions([[R + _gap(normal), 0.0, 0.0]])
    return context, integrator


@pytest.mark.parametrize("custom", [False, True], ids=["shellforce", "custom"])
def test_bead_slides_and_stops_as_coulomb_says(custom):
    n, mu, v0, dt = 20.0, 0.3, 1.0, 1e-4
    context, integrator = _bead(n, 0.0, mu, dt, custom)
    context.setVelocities([[0.0, 0.0, v0]])
    a = mu * n / MASS
    integrator.step(int(0.5 * v0 / a / dt))
    st = context.getState(getVelocities=True)
    t = st.getTime()._value
    assert st.getVelocities()[0][2]._value == pytest.approx(v0 - a * t, abs=1e-9)
    assert integrator.getCoreFrictionForceZ() == pytest.approx(-mu * n, rel=1e-9)
    integrator.step(int(v0 / a / dt))
    st = context.getState(getVelocities=True, getPositions=True)
    assert st.getVelocities()[0][2]._value == 0.0
    assert st.getPositions()[0][2]._value == pytest.approx(v0**2 / (2 * a), abs=v0 * dt)
    z = st.getPositions()[0][2]._value
    assert integrator.getFrictionWork() == pytest.approx(mu * n * z, rel=1e-12)  # mu N x distance
    # = the kinetic energy, up to the scheme's half-step offset m v0 a dt / 2
    assert abs(integrator.getFrictionWork() - 0.5 * MASS * v0**2) <= 0.51 * MASS * v0 * a * dt


@pytest.mark.parametrize("ratio", [0.5, 0.999, 1.5])
def test_bead_sticks_below_the_threshold(ratio):
    n, mu, dt, steps = 20.0, 0.3, 1e-3, 2000
    context, integrator = _bead(n, ratio * mu * n, mu, dt)
    integrator.step(steps)
    z = context.getState(getPositions=True).getPositions()[0][2]._value
    if ratio < 1:
        assert z == 0.0
        assert integrator.getCoreFrictionForceZ() == pytest.approx(-ratio * mu * n, rel=1e-12)
        assert integrator.getFrictionWork() == 0.0
    else:  # kick-drift from rest at a = (F - mu N) / m: z_k = a dt^2 k (k + 1) / 2
        a = (ratio - 1) * mu * n / MASS
        assert z == pytest.approx(a * dt**2 * steps * (steps + 1) / 2, rel=1e-9)
        assert integrator.getFrictionWork() == pytest.approx(mu * n * z, rel=1e-9)


def _thrown_shell(mu, threads=None, steps=4000, far=False, dt=5e-4):
    """The small shell (a soft one) thrown inward and twisted onto the core at T = 0, no Langevin
    friction."""
    d = {**SMALL, "core": {"R_in": 3.0, "friction": mu}, "walls": None}
    d = {k: v for k, v in d.items() if v is not None}
    d["shell"] = {**d["shell"], "ks": 500.0}
    d["dynamics"] = {"temperature": 0.0, "friction": 0.0, "dt": dt}
    d["run"] = {"steps": steps, "threads": threads} if threads else {"steps": steps}
    built = build_system(scene_from_dict(d))
    integrator = make_integrator(built.scene)
    integrator.setParallelThreshold(1)
    props = {"Threads": str(threads)} if threads else {}
    context = openmm.Context(built.system, integrator, openmm.Platform.getPlatformByName("CPU"), props)
    x = built.positions
    context.setPositions(x)
    rho = np.hypot(x[:, 0], x[:, 1])
    inward = -np.c_[x[:, 0] / rho, x[:, 1] / rho, np.zeros(len(x))]
    twist = np.c_[-x[:, 1] / rho, x[:, 0] / rho, np.zeros(len(x))]
    speed = (0.0 if far else 6.0) * inward + 1.5 * twist + [0.0, 0.0, 1.0]
    context.setVelocities(speed)
    return built, context, integrator


def _energy(context, integrator):
    st = context.getState(getEnergy=True)
    return st.getPotentialEnergy()._value + st.getKineticEnergy()._value, integrator.getFrictionWork()


def test_dissipated_energy_is_the_friction_work():
    """E + W_friction stays at E(0) (T = 0, gamma = 0); without friction E itself does, to the scheme's
    own error, which bounds what the balance may miss."""
    drift = {}
    for mu in (0.0, 0.5):
        built, context, integrator = _thrown_shell(mu, steps=10000, dt=2e-4)
        e0, _ = _energy(context, integrator)
        worst, work = 0.0, 0.0
        for _ in range(40):
            integrator.step(250)
            e, work = _energy(context, integrator)
            worst = max(worst, abs(e + work - e0))
        drift[mu] = worst, work, e0
    worst0, work0, e0 = drift[0.0]
    worst, work, _ = drift[0.5]
    assert work0 == 0.0
    # measured: W = 2558 of E(0) = 6378; the balance misses at most 27, E alone wanders by 30
    assert work > 0.2 * e0  # friction took a good share of the energy
    assert worst < 1.5 * worst0 and worst < 0.02 * work, (worst, worst0, work)


def test_friction_without_contact_is_the_frictionless_trajectory():
    a = _thrown_shell(0.0, steps=300, far=True)
    b = _thrown_shell(0.5, steps=300, far=True)
    for _, context, integrator in (a, b):
        integrator.step(300)
    xa = a[1].getState(getPositions=True, getVelocities=True)
    xb = b[1].getState(getPositions=True, getVelocities=True)
    assert np.array_equal(xa.getPositions(asNumpy=True), xb.getPositions(asNumpy=True))
    assert np.array_equal(xa.getVelocities(asNumpy=True), xb.getVelocities(asNumpy=True))
    assert b[2].getFrictionWork() == 0.0


def test_zero_coefficients_are_todays_run():
    zero = replace(scene_from_dict(SMALL), **{"core.friction": 0.0, "walls.friction": 0.0})
    assert not zero.has_friction
    assert isinstance(make_integrator(zero), openmm.Integrator)
    assert make_integrator(zero).getCoreFriction() == 0.0
    built = build_system(zero)
    from omm_coreshell.run.sampling import columns_for

    assert columns_for(built) == COLUMNS
    with_friction = build_system(scene_from_dict(SMALL))
    assert [c[0] for c in columns_for(with_friction)] == [c[0] for c in COLUMNS + FRICTION_COLUMNS]


def test_threads_do_not_change_the_results():
    runs = []
    for threads in (1, 2):
        _, context, integrator = _thrown_shell(0.5, threads=threads, steps=600)
        integrator.step(600)
        st = context.getState(getPositions=True)
        runs.append(
            (
                st.getPositions(asNumpy=True)._value,
                integrator.getFrictionWork(),
                integrator.getCoreFrictionForceZ(),
            )
        )
    (x1, w1, f1), (x2, w2, f2) = runs
    assert w1 > 0
    assert np.array_equal(x1, x2) and w1 == w2 and f1 == f2


def test_resumed_run_is_exact(tmp_path):
    scene = replace(scene_from_dict(SMALL), **{"run.steps": 1500})
    a = Run(scene, tmp_path / "a", progress=False).run()
    b = tmp_path / "b"
    Run(scene, b, steps=1000, progress=False).run()  # checkpoint at 900, rows to 1000
    Run(None, b, resume=True, progress=False).run()
    ra, rb = pd.read_csv(a / "report.csv"), pd.read_csv(b / "report.csv")
    assert list(ra.columns[-2:]) == ["W_friction", "F_friction_core"]
    assert ra.W_friction.iloc[-1] > 0 and ra.W_friction.is_monotonic_increasing
    assert list(ra.step) == list(rb.step)
    assert np.array_equal(ra.values, rb.values)


def test_state_resume_continues_the_friction_work(tmp_path):
    _, c2, i2 = _thrown_shell(0.5, steps=600)
    i2.step(400)
    StateCompanion(c2).save_beside(tmp_path / "checkpoint.chk", 400)
    work = i2.getFrictionWork()
    i2.step(200)
    straight = i2.getFrictionWork()
    _, c3, i3 = _thrown_shell(0.5, steps=600)
    with pytest.warns(PortableResumeWarning):
        restore(c3, tmp_path, platform="CPU", ran_on="Reference", switched=True)
    assert i3.getFrictionWork() == work
    i3.step(200)
    assert i3.getFrictionWork() == pytest.approx(straight, rel=1e-12)


@pytest.mark.parametrize("key", ["core.friction", "walls.friction"])
@pytest.mark.parametrize("bad", [-0.1, math.nan, math.inf])
def test_bad_coefficients_are_refused_with_the_key(key, bad):
    with pytest.raises(SceneError, match=key.replace(".", r"\.")):
        replace(scene_from_dict(SMALL), **{key: bad})


@pytest.mark.parametrize("platform", ["CUDA", "OpenCL"])
def test_gpu_platforms_refuse_friction_with_the_key(platform):
    with pytest.raises(SceneError, match=r"core\.friction.*CPU"):
        replace(scene_from_dict(SMALL), **{"run.platform": platform})
    plain = replace(scene_from_dict(SMALL), **{"core.friction": 0.0, "walls.friction": 0.0})
    assert replace(plain, **{"run.platform": platform}).run.platform == platform


def test_adaptive_protocol_with_friction_resumes_exactly(tmp_path):
    """Friction works under the adaptive wall (the same ShellIntegrator): its columns and the adaptive
    protocol's are both in report.csv, the friction work grows, and a stopped run resumed equals a
    straight one."""
    scene = replace(scene_from_dict(SMALL), **{"walls.protocol": "adaptive", "run.steps": 1500})
    a = Run(scene, tmp_path / "a", progress=False).run()
    b = tmp_path / "b"
    Run(scene, b, steps=1000, progress=False).run()
    Run(None, b, resume=True, progress=False).run()
    ra, rb = pd.read_csv(a / "report.csv"), pd.read_csv(b / "report.csv")
    assert {"W_friction", "F_friction_core", "v_wall", "held"} <= set(ra.columns)
    assert ra.W_friction.iloc[-1] > 0 and ra.W_friction.is_monotonic_increasing
    assert np.array_equal(ra.values, rb.values)


@pytest.mark.parametrize("key", ["core.friction", "walls.friction"])
def test_quasistatic_friction_refuses_thermal_seeding_with_the_key(key):
    """The quasistatic protocol's friction is the relaxation's (tests/run/test_static_friction.py);
    thermal seeding would add the dynamics' friction to it, so it is refused, naming the key."""
    walls = {"v": -0.05, "target": 0.97, "protocol": "quasistatic"}
    tables = {**SMALL, "core": {"R_in": 3.0}, "walls": walls}
    section, name = key.split(".")
    tables[section] = {**tables[section], name: 0.3}
    assert scene_from_dict(tables).has_friction  # random seeding (the default) takes it
    tables["walls"] = {**tables["walls"], "imperfection": "thermal"}
    with pytest.raises(SceneError, match=r"walls.imperfection.*friction"):
        scene_from_dict(tables)
