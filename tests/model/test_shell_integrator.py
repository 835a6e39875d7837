"""The compiled Langevin integrator (ShellIntegrator, plugin/) against OpenMM's LangevinMiddleIntegrator.

- At temperature 0 it is LangevinMiddleIntegrator's scheme to the last bit (same platform, same
  forces), on a deformed shell with every term.
- Its normals are standard normal (moments, the tail beyond the ziggurat's base, a chi-square over
  bins and the Kolmogorov-Smirnov distance to the normal CDF, computed here with math.erf).
- One step from rest with no force is the O-step's formula applied to exactly those normals.
- The noise depends on (seed, step, bead) only: the same trajectory on 1 and 2 threads, after a
  checkpoint and after a State round trip; a different one for another seed.
- Harmonic beads equilibrate to <E_pot> = 3/2 N kT, as LangevinMiddleIntegrator's do.
- It refuses what it cannot do (constraints, GPU platforms, another integrator's checkpoint), and
  make_integrator picks it exactly where the compiled force runs on Reference or CPU.
"""

import copy
import math

import numpy as np
import openmm
import pytest
from shells import BASE, deformed

from omm_coreshell import build_system, scene_from_dict
from omm_coreshell.model import plugin
from omm_coreshell.run.platform import KB, available_platforms, kelvin, make_integrator

pytestmark = pytest.mark.skipif(not plugin.AVAILABLE, reason=plugin.REASON or "plugin unavailable")

ZIGGURAT_R = 3.442619855899  # the base layer's edge: beyond it the tail sampler runs


def _shell_scene(temperature=0.0, forces="plugin", platform="CPU"):
    d = copy.deepcopy(BASE)
    d["dynamics"] = {"temperature": temperature, "friction": 1.0, "dt": 5e-4, "seed": 11}
    d["run"] = {"forces": forces, "platform": platform}
    return scene_from_dict(d)


def _context(system, integrator, platform="CPU", threads=None):
    props = {"Threads": str(threads)} if threads else {}
    return openmm.Context(system, integrator, openmm.Platform.getPlatformByName(platform), props)


def _free_system(n, mass=1.0):
    system = openmm.System()
    for _ in range(n):
        system.addParticle(mass)
    return system


def _state(ctx):
    st = ctx.getState(getPositions=True, getVelocities=True)
    return st.getPositions(asNumpy=True)._value, st.getVelocities(asNumpy=True)._value


@pytest.mark.parametrize("platform", ["Reference", "CPU"])
def test_zero_temperature_is_langevin_middle_bit_for_bit(platform):
    scene = _shell_scene(temperature=0.0)
    built = build_system(scene)
    x0 = deformed(built, squeeze=0.9, noise=0.03)
    out = []
    for integrator in (
        plugin.make_integrator(0.0, 1.0, 5e-4, 3),
        openmm.LangevinMiddleIntegrator(0.0, 1.0, 5e-4),
    ):
        ctx = _context(built.system, integrator, platform, 1 if platform == "CPU" else None)
        ctx.setPositions(x0)
        ctx.setVelocities(np.full_like(x0, 0.01))
        integrator.step(60)
        out.append(_state(ctx))
    (xa, va), (xb, vb) = out
    assert np.abs(xa - x0).max() > 1e-4  # it moved
    np.testing.assert_array_equal(xa, xb)
    np.testing.assert_array_equal(va, vb)


def _normal_cdf(x):
    return 0.5 * (1 + np.vectorize(math.erf)(x / math.sqrt(2)))


def test_normals_are_standard_normal():
    z = np.array(plugin._module.ShellIntegrator.sampleNormals(5, 17, 0, 200_000))
    n = z.size
    assert abs(z.mean()) < 5 / math.sqrt(n)
    assert abs(z.var() - 1) < 5 * math.sqrt(2 / n)
    kurtosis = np.mean((z - z.mean()) ** 4) / z.var() ** 2
    assert abs(kurtosis - 3) < 5 * math.sqrt(24 / n)
    p_tail = math.erfc(ZIGGURAT_R / math.sqrt(2))  # both tails beyond the base layer
    expected = n * p_tail
    assert abs((np.abs(z) > ZIGGURAT_R).sum() - expected) < 5 * math.sqrt(expected)
    # Chi-square over 40 bins of equal normal probability (edges from the normal quantiles)
    grid = np.linspace(-6, 6, 4001)
    edges = np.interp(np.linspace(0, 1, 41)[1:-1], _normal_cdf(grid), grid)
    counts = np.bincount(np.searchsorted(edges, z), minlength=40)
    chi2 = ((counts - n / 40) ** 2 / (n / 40)).sum()
    assert chi2 < 39 + 5 * math.sqrt(2 * 39)
    # Kolmogorov-Smirnov distance on a subsample (the erf is evaluated in Python)
    s = np.sort(z[::20])
    cdf = _normal_cdf(s)
    d = max((np.arange(1, s.size + 1) / s.size - cdf).max(), (cdf - np.arange(s.size) / s.size).max())
    assert d < 1.95 / math.sqrt(s.size)  # 0.1% level


def test_normals_differ_between_steps_beads_and_seeds():
    sample = plugin._module.ShellIntegrator.sampleNormals
    a = np.array(sample(5, 17, 0, 20_000))
    for other in (sample(5, 18, 0, 20_000), sample(6, 17, 0, 20_000), sample(5, 17, 1, 20_000)):
        r = np.corrcoef(a, np.array(other))[0, 1]
        assert abs(r) < 5 / math.sqrt(a.size)


def test_one_step_from_rest_is_the_o_step_on_those_normals():
    n, temperature, friction, dt, seed = 5000, 300.0, 4.0, 0.002, 9
    integrator = plugin.make_integrator(temperature, friction, dt, seed)
    ctx = _context(_free_system(n, mass=2.0), integrator, "CPU", 1)
    x0 = np.random.default_rng(0).uniform(-5, 5, (n, 3))
    ctx.setPositions(x0)
    ctx.setVelocities(np.zeros((n, 3)))
    ctx.setStepCount(40)
    integrator.step(1)
    x, v = _state(ctx)
    a = math.exp(-friction * dt)
    scale = math.sqrt((1 - a * a) * KB * temperature / 2.0)
    z = np.array(plugin._module.ShellIntegrator.sampleNormals(seed, 40, 0, n)).reshape(n, 3)
    np.testing.assert_allclose(v, scale * z, rtol=1e-12, atol=0)
    np.testing.assert_allclose(x, x0 + v * dt / 2, rtol=1e-12, atol=1e-15)
    assert ctx.getStepCount() == 41


def test_same_noise_on_one_and_two_threads():
    n = 9000  # above the parallel threshold: two threads split the beads
    runs = []
    for threads in (1, 2):
        integrator = plugin.make_integrator(100.0, 1.0, 0.002, 4)
        ctx = _context(_free_system(n), integrator, "CPU", threads)
        ctx.setPositions(np.zeros((n, 3)))
        ctx.setVelocities(np.zeros((n, 3)))
        integrator.step(25)
        runs.append(_state(ctx))
    np.testing.assert_array_equal(runs[0][0], runs[1][0])
    np.testing.assert_array_equal(runs[0][1], runs[1][1])


def test_checkpoint_and_state_continue_the_same_noise():
    scene = _shell_scene(temperature=0.01)
    built = build_system(scene)
    x0 = deformed(built, squeeze=0.9, noise=0.03)

    def fresh():
        ctx = _context(built.system, make_integrator(scene), "CPU", 2)
        ctx.setPositions(x0)
        ctx.setVelocitiesToTemperature(kelvin(0.01), 1)
        return ctx

    straight = fresh()
    straight.getIntegrator().step(30)
    chk = straight.createCheckpoint()
    state = openmm.XmlSerializer.serialize(straight.getState(getPositions=True, getVelocities=True))
    straight.getIntegrator().step(30)
    want = _state(straight)

    resumed = fresh()
    resumed.loadCheckpoint(chk)
    resumed.getIntegrator().step(30)
    restored = fresh()
    restored.setState(openmm.XmlSerializer.deserialize(state))
    assert restored.getStepCount() == 30
    restored.getIntegrator().step(30)
    for ctx in (resumed, restored):
        got = _state(ctx)
        np.testing.assert_array_equal(got[0], want[0])
        np.testing.assert_array_equal(got[1], want[1])

    other = build_system(scene)  # another seed: another trajectory
    integrator = plugin.make_integrator(kelvin(0.01), 1.0, 5e-4, 12)
    ctx = _context(other.system, integrator, "CPU", 2)
    ctx.setState(openmm.XmlSerializer.deserialize(state))
    integrator.step(30)
    assert np.abs(_state(ctx)[1] - want[1]).max() > 1e-6


def test_seed_zero_is_new_each_time_and_kept_by_the_checkpoint():
    n = 300
    runs = []
    for _ in range(2):
        integrator = plugin.make_integrator(100.0, 1.0, 0.002, 0)
        ctx = _context(_free_system(n), integrator, "CPU", 1)
        ctx.setPositions(np.zeros((n, 3)))
        chk = ctx.createCheckpoint()
        integrator.step(1)
        runs.append((_state(ctx)[1], chk))
    assert np.abs(runs[0][0] - runs[1][0]).max() > 0
    integrator = plugin.make_integrator(100.0, 1.0, 0.002, 0)
    ctx = _context(_free_system(n), integrator, "CPU", 1)
    ctx.loadCheckpoint(runs[0][1])
    integrator.step(1)
    np.testing.assert_array_equal(_state(ctx)[1], runs[0][0])


def _harmonic_system(n, k):
    system = _free_system(n)
    force = openmm.CustomExternalForce("0.5*k*(x^2 + y^2 + z^2)")
    force.addGlobalParameter("k", k)
    for i in range(n):
        force.addParticle(i, [])
    system.addForce(force)
    return system


def test_harmonic_beads_reach_the_temperature_as_langevin_middle_does():
    n, k, temperature, dt = 1000, 50.0, 200.0, 0.02
    kT = KB * temperature
    means = {}
    for name, integrator in (
        ("shell", plugin.make_integrator(temperature, 2.0, dt, 21)),
        ("openmm", openmm.LangevinMiddleIntegrator(temperature, 2.0, dt)),
    ):
        if name == "openmm":
            integrator.setRandomNumberSeed(21)
        ctx = _context(_harmonic_system(n, k), integrator, "CPU", 1)
        ctx.setPositions(np.zeros((n, 3)))
        integrator.step(500)
        samples = []
        for _ in range(200):
            integrator.step(5)
            samples.append(ctx.getState(getEnergy=True).getPotentialEnergy()._value)
        means[name] = np.mean(samples)
    want = 1.5 * n * kT
    # each sample's standard deviation is sqrt(3 N / 2) kT; 200 samples, correlated over ~1/(2 gamma)
    tolerance = 5 * math.sqrt(1.5 * n) * kT / math.sqrt(200 / 3)
    for name, mean in means.items():
        assert abs(mean - want) < tolerance, (name, mean, want)


def test_refuses_constraints_and_checkpoints_of_other_integrators():
    system = _free_system(4)
    system.addConstraint(0, 1, 1.0)
    with pytest.raises(openmm.OpenMMException, match="constraints"):
        _context(system, plugin.make_integrator(1.0, 1.0, 0.001), "CPU", 1)
    ctx = _context(_free_system(4), openmm.LangevinMiddleIntegrator(1.0, 1.0, 0.001), "CPU", 1)
    ctx.setPositions(np.zeros((4, 3)))
    chk = ctx.createCheckpoint()
    mine = _context(_free_system(4), plugin.make_integrator(1.0, 1.0, 0.001), "CPU", 1)
    with pytest.raises(openmm.OpenMMException, match="not written by a ShellIntegrator"):
        mine.loadCheckpoint(chk)
    with pytest.raises(openmm.OpenMMException, match="negative"):
        plugin.make_integrator(-1.0, 1.0, 0.001)


@pytest.mark.skipif("OpenCL" not in available_platforms(), reason="no OpenCL platform")
def test_runs_where_its_kernels_are():
    """The integrator's and the force's kernels exist for Reference and CPU only (KernelFactory of
    plugin/platforms/reference): OpenMM refuses OpenCL for either, and picks CPU, not the faster
    OpenCL, when no platform is named."""
    params = {"core_radius": 1.0, "core_eps": 1.0, "core_sigma": 1.0}
    force = plugin.make_force("core", [[0], [1]], None, params)
    for integrator, system in (
        (plugin.make_integrator(1.0, 1.0, 0.001), _free_system(4)),
        (openmm.VerletIntegrator(0.001), _free_system(4)),
    ):
        if isinstance(integrator, openmm.VerletIntegrator):
            system.addForce(copy.copy(force))
        with pytest.raises(openmm.OpenMMException, match="does not support all required kernels"):
            _context(system, integrator, "OpenCL")
        assert openmm.Context(system, integrator).getPlatform().getName() == "CPU"


@pytest.mark.parametrize(
    "forces, platform, compiled",
    [("auto", "CPU", True), ("auto", "Reference", True), ("plugin", "CPU", True), ("custom", "CPU", False)]
    + ([("auto", "OpenCL", False)] if "OpenCL" in available_platforms() else []),
)
def test_make_integrator_picks_it_where_the_compiled_force_runs_on_cpu(forces, platform, compiled):
    scene = _shell_scene(temperature=0.02, forces=forces, platform=platform)
    integrator = make_integrator(scene)
    assert plugin.is_shell_integrator(integrator) == compiled
    assert isinstance(integrator, openmm.Integrator)
    plain = [getattr(v, "_value", v) for v in (integrator.getTemperature(), integrator.getFriction())]
    assert plain == pytest.approx([kelvin(0.02), 1.0])
    assert getattr(integrator.getStepSize(), "_value", integrator.getStepSize()) == pytest.approx(5e-4)
    assert integrator.getRandomNumberSeed() == 11
