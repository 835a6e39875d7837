"""The compiled shell force (plugin/, omm_coreshell.model.plugin) against OpenMM's Custom forces.

Every term's energy and forces equal the Custom forces' (relative 1e-10, double) on Reference and
CPU (1 and 2 threads) at configurations that reach every branch; every plasticity mode; straight
angles; the global parameters read from the Context; permanent-set updates; the XML round trip,
copies and pickles; a resumed run bitwise equal to a straight one; the fallback where the plugin
is absent.  Skipped (with the reason) where the plugin was not built.
"""

import copy
import math
import pickle

import mdtraj as md
import numpy as np
import openmm
import pandas as pd
import pytest
import shells
from shells import BASE, deformed

from omm_coreshell import Run, build_system, replace, scene_from_dict
from omm_coreshell.model import forces as forces_mod
from omm_coreshell.model import plugin
from omm_coreshell.model.lattice import angles_of
from omm_coreshell.model.plasticity import bend_force, permanent_set
from omm_coreshell.model.scene import SceneError
from omm_coreshell.run.platform import make_integrator

needs_plugin = pytest.mark.skipif(not plugin.AVAILABLE, reason=plugin.REASON or "plugin unavailable")
TERMS = ("stretch", "bend", "core", "wall_fixed", "wall_moving", "wca")
PLATFORMS = [("Reference", None), ("CPU", 1), ("CPU", 2)]
RTOL = 1e-10


def scene_of(forces, plasticity="softening", big=False, **changes):
    d = copy.deepcopy(BASE)
    d["shell"]["plasticity"] = plasticity
    if big:  # thousands of terms: with threaded(), every term takes the threaded path
        # (a small yield angle: at R0 = 8 the ring angles are within 10 degrees of straight)
        d["shell"].update({"R0": 8.0, "L0": 40.0, "yield_angle": 4.0})
        d["core"]["R_in"] = 7.0
    d.setdefault("run", {})["forces"] = forces
    return replace(scene_from_dict(d), **changes) if changes else scene_from_dict(d)


def threaded(built):
    """Every compiled force of ``built`` split over the threads whatever its size (by default small
    forces run on the calling thread: ShellForce.setParallelThreshold)."""
    for f in built.system.getForces():
        if plugin.is_shell_force(f):
            plugin.as_shell_force(f).setParallelThreshold(0)
    return built


def context(system, platform, threads):
    props = {"Threads": str(threads)} if threads else {}
    return openmm.Context(
        system, openmm.VerletIntegrator(1e-4), openmm.Platform.getPlatformByName(platform), props
    )


def per_term(ctx, built, x, params):
    ctx.setPositions(x)
    for k, v in params.items():
        ctx.setParameter(k, v)
    out = {}
    for name, g in built.groups.items():
        st = ctx.getState(getEnergy=True, getForces=True, groups={g})
        out[name] = (st.getPotentialEnergy()._value, st.getForces(asNumpy=True)._value)
    return out


def contact_configuration(built, seed=0):
    """The shared deformed shell, with angles beyond yield of both signs, beads inside the core's
    contact range and both walls moved into contact (returned as parameter values)."""
    x = deformed(built, seed=seed)
    rng = np.random.default_rng(seed + 1)
    idx = rng.choice(len(x), size=max(4, len(x) // 20), replace=False)
    x[idx] += rng.normal(scale=0.35, size=(len(idx), 3))  # kinks well beyond 10 degrees
    sigma = built.scene.walls.sigma
    params = {
        "wall_fixed_z": float(x[:, 2].min()) + 0.3 * sigma,
        "wall_moving_z": float(x[:, 2].max()) - 0.3 * sigma,
    }
    return x, params


def assert_branches(built, x, params):
    s, c, w = built.scene.shell, built.scene.core, built.scene.walls
    d = angles_of(x, built.lattice.angles) - built.rest_angles
    dy = math.radians(s.yield_angle)
    assert (d > dy).sum() > 0 and (d < -dy).sum() > 0, "no angle beyond yield of both signs"
    rho = np.hypot(x[:, 0], x[:, 1]) - c.R_in
    assert (rho < c.range).sum() > 0, "no bead in the core's range"
    assert (x[:, 2] - params["wall_fixed_z"] < w.range).sum() > 0
    assert (params["wall_moving_z"] - x[:, 2] < w.range).sum() > 0


def assert_same(a, b, rtol=RTOL):
    for name in a:
        ea, fa = a[name]
        eb, fb = b[name]
        assert abs(ea - eb) <= rtol * max(abs(ea), 1e-300), (name, ea, eb)
        scale = max(np.abs(fa).max(), 1e-300)
        assert np.abs(fa - fb).max() <= rtol * scale, (name, np.abs(fa - fb).max(), scale)


PLASTIC_MODES = ["none", "softening", "permanent_set", "torque_halved"]
# The Custom force of "torque_halved" where forces.bending_expression does not know it (yet).
TORQUE_HALVED = (
    "shell_kb*(0.5*bend_d^2 - 0.25*step(abs(bend_d) - shell_yield)*(bend_d^2 - shell_yield^2));"
    " bend_d = theta - theta0"
)


def custom_bend_expression(plasticity):
    try:
        return forces_mod.bending_expression(plasticity)
    except ValueError:
        if plasticity == "torque_halved":
            return TORQUE_HALVED
        raise


def _replace_bend(built, force):
    index, old = bend_force(built.system)
    force.setForceGroup(old.getForceGroup())
    force.setName("bend")
    built.system.removeForce(index)
    built.system.addForce(force)


def both_builts(plasticity, big=False):
    """(Custom, compiled) BuiltSystems of the shared shell with ``plasticity``; where the scene does
    not accept the mode, a softening shell whose bending forces are replaced by that mode's."""
    try:
        return build_system(scene_of("custom", plasticity, big)), build_system(
            scene_of("plugin", plasticity, big)
        )
    except SceneError:
        custom, compiled = (build_system(scene_of(k, "softening", big)) for k in ("custom", "plugin"))
    params = {
        "shell_kb": custom.scene.shell.bending_stiffness,
        "shell_yield": math.radians(custom.scene.shell.yield_angle),
    }
    cf = openmm.CustomAngleForce(custom_bend_expression(plasticity))
    for k, v in params.items():
        cf.addGlobalParameter(k, v)
    cf.addPerAngleParameter("theta0")
    for (a, b, c), t0 in zip(custom.lattice.angles.tolist(), custom.rest_angles.tolist()):
        cf.addAngle(a, b, c, [t0])
    _replace_bend(custom, cf)
    _replace_bend(
        compiled, plugin.make_force("bend", compiled.lattice.angles, compiled.rest_angles, params, plasticity)
    )
    return custom, compiled


# ---------------------------------------------------------------------------------------------
# The forces


@needs_plugin
def test_builder_uses_the_plugin_with_the_same_groups_names_and_parameters():
    custom = build_system(scene_of("custom"))
    compiled = build_system(scene_of("plugin"))
    assert custom.groups == compiled.groups
    by_name = {f.getName(): f for f in compiled.system.getForces()}
    for f in custom.system.getForces():
        g = by_name[f.getName()]
        assert g.getForceGroup() == f.getForceGroup()
        assert plugin.is_shell_force(g) == (f.getName() in TERMS)
        if f.getName() in TERMS:
            names = {
                f.getGlobalParameterName(i): f.getGlobalParameterDefaultValue(i)
                for i in range(f.getNumGlobalParameters())
            }
            sf = plugin.as_shell_force(g)
            got = {
                sf.getGlobalParameterName(i): sf.getGlobalParameterDefaultValue(i)
                for i in range(sf.getNumGlobalParameters())
            }
            assert got == names


@needs_plugin
@pytest.mark.parametrize("plasticity", PLASTIC_MODES)
@pytest.mark.parametrize("platform,threads", PLATFORMS, ids=["Reference", "CPU-1", "CPU-2"])
def test_every_term_equals_the_custom_forces(plasticity, platform, threads):
    big = platform == "CPU" and threads == 2
    custom, compiled = both_builts(plasticity, big)
    if big:
        threaded(compiled)
    x, params = contact_configuration(custom)
    assert_branches(custom, x, params)
    # The Custom forces in double precision (the CPU platform runs a CustomNonbondedForce in single)
    a = per_term(context(custom.system, "Reference", None), custom, x, params)
    b = per_term(context(compiled.system, platform, threads), compiled, x, params)
    assert a["wca"][0] > 0  # beads within each other's WCA range
    assert_same(a, b)


@needs_plugin
def test_threaded_and_serial_agree_and_repeat_bitwise():
    built = build_system(scene_of("plugin", big=True))
    threaded(built)
    x, params = contact_configuration(built)
    one = per_term(context(built.system, "CPU", 1), built, x, params)
    two = per_term(context(built.system, "CPU", 2), built, x, params)
    again = per_term(context(built.system, "CPU", 2), built, x, params)
    assert_same(one, two, 1e-12)
    for name in TERMS:
        assert two[name][0] == again[name][0] and np.array_equal(two[name][1], again[name][1]), name


@needs_plugin
@pytest.mark.parametrize("threads", [1, 2])
def test_wca_verlet_list_follows_the_beads(threads):
    """One Context through a sequence of configurations (every bead drifting past half the skin, then a
    single bead jumping into another's range): its WCA equals a fresh Custom evaluation at each."""
    custom = build_system(scene_of("custom", big=True))
    compiled = threaded(build_system(scene_of("plugin", big=True)))
    x, params = contact_configuration(custom)
    ref = context(custom.system, "Reference", None)
    ctx = context(compiled.system, "CPU", threads)
    g = {compiled.groups["wca"]}
    rng = np.random.default_rng(3)
    wca = [f for f in compiled.system.getForces() if f.getName() == "wca"][0]
    skin = plugin.as_shell_force(wca).getSkin()
    start = x.copy()
    for step in range(12):
        if step < 10:
            x = x + rng.normal(scale=0.04, size=x.shape)
        else:  # one bead onto a non-bonded neighbour's position, 0.8 sigma off
            i = 17
            others = np.linalg.norm(x - x[i], axis=1)
            others[i] = np.inf
            j = int(np.argsort(others)[8])
            x = x.copy()
            x[i] = x[j] + np.array([0.8, 0.0, 0.0])
        out = []
        for c in (ref, ctx):
            c.setPositions(x)
            st = c.getState(getEnergy=True, getForces=True, groups=g)
            out.append((st.getPotentialEnergy()._value, st.getForces(asNumpy=True)._value))
        (ea, fa), (eb, fb) = out
        assert abs(ea - eb) <= RTOL * abs(ea), (step, ea, eb)
        assert np.abs(fa - fb).max() <= RTOL * np.abs(fa).max(), step
    assert np.abs(x - start).max(axis=1).mean() > skin / 2  # the beads did move past half the skin


@needs_plugin
def test_bend_angle_over_the_whole_range():
    """theta - theta0 from -180 to 180 degrees (every branch of the compiled atan: |t| below 0.66,
    up to tan(3 pi/8), beyond, and atan2 past 90 degrees) against numpy's arctan2, one term each."""
    rng = np.random.default_rng(5)
    n = 4000
    theta = rng.uniform(1e-3, math.pi, n)
    theta0 = rng.uniform(0.0, math.pi, n)
    s = openmm.System()
    x = []
    for k in range(n):
        for _ in range(3):
            s.addParticle(1.0)
        r1, r2 = rng.uniform(0.5, 2.0, 2)
        c, sn = math.cos(theta[k]), math.sin(theta[k])
        x += [[r1, 0.0, 3.0 * k], [0.0, 0.0, 3.0 * k], [r2 * c, r2 * sn, 3.0 * k]]
    x = np.array(x)
    f = plugin.make_force("bend", np.arange(3 * n).reshape(n, 3), theta0, {"shell_kb": 2.0})
    f.setForceGroup(1)
    s.addForce(f)
    ctx = context(s, "CPU", 1)
    ctx.setPositions(x)
    u, w = x[0::3] - x[1::3], x[2::3] - x[1::3]
    th = np.arctan2(np.linalg.norm(np.cross(u, w), axis=1), np.einsum("ij,ij->i", u, w))
    want = (th - theta0) ** 2  # kb/2 d^2 with kb = 2
    assert np.abs(th - theta0).max() > 3.0 and (np.abs(th - theta0) < 0.1).sum() > 50
    got = ctx.getState(getEnergy=True, groups={1}).getPotentialEnergy()._value
    assert got == pytest.approx(want.sum(), rel=1e-13)
    # and term by term, through the rest values: zero energy where theta0 is set to the measured angle
    f2 = plugin.as_shell_force(s.getForce(0))
    f2.setRestValues(list(th))
    f2.updateParametersInContext(ctx)
    assert abs(ctx.getState(getEnergy=True, groups={1}).getPotentialEnergy()._value) < 1e-20 * n + 1e-24


def _three_beads(h, kb=50.0, theta0=math.pi, plasticity="softening", dy=math.radians(10)):
    """Three beads on the z axis, the middle one moved by h along x: theta = pi - 2 atan(h)."""
    x = np.array([[0.0, 0.0, -1.0], [h, 0.0, 0.0], [0.0, 0.0, 1.0]])
    systems = []
    for kind in ("custom", "plugin"):
        s = openmm.System()
        for _ in range(3):
            s.addParticle(1.0)
        params = {"shell_kb": kb, "shell_yield": dy} if plasticity != "none" else {"shell_kb": kb}
        if kind == "custom":
            f = openmm.CustomAngleForce(custom_bend_expression(plasticity))
            for k, v in params.items():
                f.addGlobalParameter(k, v)
            f.addPerAngleParameter("theta0")
            f.addAngle(0, 1, 2, [theta0])
        else:
            f = plugin.make_force("bend", [[0, 1, 2]], [theta0], params, plasticity)
        s.addForce(f)
        systems.append(s)
    return x, systems


@needs_plugin
@pytest.mark.parametrize("h", [0.0, 5e-8, 0.3, -0.3], ids=["pi", "pi-1e-7", "bent", "bent-other-side"])
def test_straight_angles(h):
    """theta0 = pi, the angle exactly straight and within 1e-7 of it (and bent beyond yield).

    The compiled force's d is exact: d = (pi - fl(pi)) - 2 atan|h| (fl(pi), the rest angle as stored,
    lies 1.2e-16 below pi), to 1e-12.  OpenMM's theta is fl(pi) - 2 atan|h| near pi, 1.2e-16 off, so
    its energy there is exact only to that (2.4e-9 relative at 1e-7); elsewhere both agree to 1e-10.
    The forces are the exact gradient (2 kb d sign(h) / (1 + h^2) on the middle bead), zero when
    exactly straight.  OpenMM's angle forces clamp |u x w| at 1e-6, which scales their force down
    below that (by 0.1 here at 1e-7): there only the compiled force is compared with the gradient."""
    kb, dy = 50.0, math.radians(10)
    x, (cs, ps) = _three_beads(h, kb)
    out = []
    for s in (cs, ps):
        ctx = context(s, "Reference", None)
        ctx.setPositions(x)
        st = ctx.getState(getEnergy=True, getForces=True)
        out.append((st.getPotentialEnergy()._value, st.getForces(asNumpy=True)._value))
    (ec, fc), (ep, fp) = out
    d = math.sin(math.pi) - 2 * math.atan(abs(h))  # sin(fl(pi)) = pi - fl(pi) to double precision
    e_exact = kb * (0.5 * d * d - 0.25 * max(0.0, abs(d) - dy) ** 2)
    assert ep == pytest.approx(e_exact, rel=1e-12)
    if h == 0.0:
        assert ec < 1e-29 and np.all(fp == 0) and np.all(fc == 0)
        return
    assert ec == pytest.approx(e_exact, rel=1e-8 if abs(h) < 1e-6 else RTOL)
    if abs(h) < 1e-6:
        assert fp[1, 0] == pytest.approx(2 * kb * d * np.sign(h) / (1 + h * h), rel=1e-9)
        assert np.abs(fp.sum(axis=0)).max() < 1e-20
    else:
        assert np.abs(fp - fc).max() <= RTOL * np.abs(fc).max()


@needs_plugin
def test_parameters_are_read_from_the_context():
    custom = build_system(scene_of("custom"))
    compiled = build_system(scene_of("plugin"))
    x, params = contact_configuration(custom)
    changed = dict(
        params,
        shell_ks=3e3,
        shell_kb=20.0,
        shell_yield=0.05,
        core_radius=3.2,
        core_eps=2.0,
        core_sigma=1.1,
        wall_eps=0.5,
        wall_sigma=0.9,
        wca_eps=1.7,
    )
    a = per_term(context(custom.system, "Reference", None), custom, x, changed)
    b = per_term(context(compiled.system, "CPU", 1), compiled, x, changed)
    assert_same(a, b)
    base = per_term(context(compiled.system, "CPU", 1), compiled, x, params)
    assert all(base[n][0] != b[n][0] for n in TERMS)


# ---------------------------------------------------------------------------------------------
# Permanent set


@needs_plugin
def test_permanent_set_updates_are_equal_with_both_force_kinds():
    from omm_coreshell.run.drivers import PermanentSetReporter

    results = []
    for kind in ("custom", "plugin"):
        built = build_system(scene_of(kind, "permanent_set"))
        x, params = contact_configuration(built)
        ctx = context(built.system, "Reference", None)
        ctx.setPositions(x)
        for k, v in params.items():
            ctx.setParameter(k, v)
        updater = PermanentSetReporter(built)
        n = updater.update(ctx, x)
        assert n > 0
        _, force = bend_force(built.system)
        st = ctx.getState(getEnergy=True, getForces=True, groups={built.groups["bend"]})
        results.append((updater.theta0, st.getPotentialEnergy()._value, st.getForces(asNumpy=True)._value))
        expect = permanent_set(
            angles_of(x, built.lattice.angles), built.rest_angles, math.radians(built.scene.shell.yield_angle)
        )
        assert np.array_equal(updater.theta0, expect)
    (t0a, ea, fa), (t0b, eb, fb) = results
    assert np.array_equal(t0a, t0b)
    assert eb == pytest.approx(ea, rel=RTOL)
    assert np.abs(fa - fb).max() <= RTOL * np.abs(fa).max()


# ---------------------------------------------------------------------------------------------
# Serialization and copies


@needs_plugin
def test_system_xml_round_trip_copies_and_pickles():
    built = build_system(scene_of("plugin"))
    x, params = contact_configuration(built)
    xml = openmm.XmlSerializer.serialize(built.system)
    assert "OmmCoreShellForce" in xml
    systems = [
        built.system,
        openmm.XmlSerializer.deserialize(xml),
        copy.deepcopy(built.system),
        pickle.loads(pickle.dumps(built.system)),
    ]
    results = [per_term(context(s, "CPU", 1), built, x, params) for s in systems]
    for r in results[1:]:
        for name in r:
            assert r[name][0] == results[0][name][0] and np.array_equal(r[name][1], results[0][name][1])
    for s in systems[1:]:
        names = [(f.getName(), f.getForceGroup(), plugin.is_shell_force(f)) for f in s.getForces()]
        assert names == [
            (f.getName(), f.getForceGroup(), plugin.is_shell_force(f)) for f in built.system.getForces()
        ]
    # a single force: copy, deepcopy, pickle keep the class, the terms and the group
    _, bend = bend_force(built.system)
    sf = plugin.as_shell_force(bend)
    for dup in (copy.copy(sf), copy.deepcopy(sf), pickle.loads(pickle.dumps(sf))):
        assert isinstance(dup, openmm.Force) and type(dup) is type(sf)
        assert dup.getForceGroup() == sf.getForceGroup() and dup.getName() == "bend"
        assert dup.getRestValues() == sf.getRestValues() and dup.getParticles() == sf.getParticles()
        assert dup.getPlasticity() == sf.getPlasticity()
        assert dup.getParallelThreshold() == sf.getParallelThreshold() == 4096


@needs_plugin
def test_bad_input_is_a_clear_error():
    with pytest.raises(openmm.OpenMMException, match="unknown kind"):
        plugin.make_force("twist", [[0, 1]])
    with pytest.raises(openmm.OpenMMException, match="need"):
        plugin.make_force("bend", [[0, 1]], [1.0], {"shell_kb": 1.0})
    f = plugin.make_force("stretch", [[0, 5]], [1.0], {"shell_ks": 1.0})
    s = openmm.System()
    for _ in range(2):
        s.addParticle(1.0)
    s.addForce(f)
    with pytest.raises(openmm.OpenMMException, match="out of range"):
        context(s, "Reference", None)
    with pytest.raises(openmm.OpenMMException, match="only a wca force"):
        plugin.make_force("stretch", [[0, 1]], [1.0], exclusions=[[0, 1]])
    for particles, message in (([[0], [1], [1]], "twice"), ([[0], [1]], "non-finite")):
        s = openmm.System()
        for _ in range(2):
            s.addParticle(1.0)
        s.addForce(plugin.make_force("wca", particles, np.ones(len(particles)), {"wca_eps": 1.0}))
        if message == "twice":  # refused when the Context is made
            with pytest.raises(openmm.OpenMMException, match=message):
                context(s, "Reference", None)
        else:
            ctx = context(s, "Reference", None)
            ctx.setPositions(np.array([[0.0, 0.0, 0.0], [np.nan, 0.0, 0.0]]))
            with pytest.raises(openmm.OpenMMException, match=message):
                ctx.getState(getEnergy=True)


# ---------------------------------------------------------------------------------------------
# Runs


#: The compiled force and integrator on one CPU thread.
PLUGIN = {"run.forces": "plugin", "run.platform": "CPU", "run.threads": 1}


@needs_plugin
@pytest.mark.parametrize(
    "changes",
    [
        {"shell.plasticity": "softening"},
        {"shell.plasticity": "permanent_set"},
        # the bend's threaded path (> 4096 angles, 2 threads); without the WCA, whose CPU kernel hands out
        # work to its threads dynamically, so that its sums are not bitwise repeatable on 2 threads
        {
            "shell.R0": 8.0,
            "shell.L0": 30.0,
            "core.R_in": 7.0,
            "shell.excluded_volume": False,
            "run.threads": 2,
        },
    ],
    ids=["softening", "permanent_set", "threaded"],
)
def test_resumed_run_equals_uninterrupted_bitwise(tmp_path, changes):
    scene = shells.scene(shells.SMALL, **{"run.steps": 1200, **PLUGIN, **changes})
    a = Run(scene, tmp_path / "a", progress=False).run()
    b = tmp_path / "b"
    Run(scene, b, steps=900, progress=False).run()
    Run(None, b, resume=True, progress=False).run()
    ra, rb = pd.read_csv(a / "report.csv"), pd.read_csv(b / "report.csv")
    assert list(ra.step) == list(rb.step) and len(ra) == scene.n_steps // scene.run.report_interval
    assert np.array_equal(ra.values, rb.values)
    ta, tb = (md.load(p / "trajectory.dcd", top=p / "topology.pdb") for p in (a, b))
    assert ta.n_frames == tb.n_frames == 6 and np.array_equal(ta.xyz, tb.xyz)
    # the run used the compiled force (system.xml names it)
    assert "OmmCoreShellForce" in (a / "system.xml").read_text()


# ---------------------------------------------------------------------------------------------
# Choice and fallback


def test_auto_uses_custom_forces_where_the_plugin_is_absent(monkeypatch):
    monkeypatch.setattr(plugin, "AVAILABLE", False)
    monkeypatch.setattr(plugin, "REASON", "the compiled shell force is not built (test)")
    monkeypatch.setattr(plugin, "_warned", True)
    built = build_system(scene_of("auto"))
    assert isinstance(bend_force(built.system)[1], openmm.CustomAngleForce)
    assert not any(plugin.is_shell_force(f) for f in built.system.getForces())
    assert any(isinstance(f, openmm.CustomNonbondedForce) for f in built.system.getForces())
    integrator = make_integrator(built.scene)
    assert isinstance(integrator, openmm.LangevinMiddleIntegrator)
    with pytest.raises(plugin.PluginUnavailable, match=r"not built \(test\)"):
        build_system(scene_of("plugin"))
    with pytest.raises(plugin.PluginUnavailable, match=r"not built \(test\)"):
        plugin.make_integrator(1.0, 1.0, 0.001)


def test_auto_warns_once_with_the_reason(monkeypatch):
    monkeypatch.setattr(plugin, "AVAILABLE", False)
    monkeypatch.setattr(plugin, "REASON", "the compiled shell force is not built (test)")
    monkeypatch.setattr(plugin, "_warned", False)
    with pytest.warns(RuntimeWarning, match="single-threaded on the CPU platform"):
        build_system(scene_of("auto"))


def test_auto_chooses_by_platform():
    assert forces_mod.uses_plugin(scene_of("custom")) is False
    for name in ("CUDA", "OpenCL", "HIP"):
        assert forces_mod.uses_plugin(scene_of("auto", **{"run.platform": name})) is False
    for name in ("Reference", "CPU"):
        assert forces_mod.uses_plugin(scene_of("auto", **{"run.platform": name})) is plugin.AVAILABLE


def test_scene_refuses_an_unknown_forces_value():
    with pytest.raises(SceneError, match="run.forces"):
        scene_of("fast")


@needs_plugin
def test_a_plugin_built_against_another_openmm_counts_as_absent(monkeypatch):
    from omm_coreshell.model import shellforce_build

    monkeypatch.setattr(shellforce_build, "OPENMM_VERSION", "0.0.1")
    module, reason = plugin._load()
    assert module is None and "built against OpenMM 0.0.1" in reason and openmm.__version__ in reason
    assert "pip install openmm==0.0.1" in reason  # says what to install
    monkeypatch.setattr(shellforce_build, "SKIPPED", "no C++ compiler found")
    assert plugin._load() == (None, "the compiled shell force is not built (no C++ compiler found)")
