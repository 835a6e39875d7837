"""The bending on GPU platforms: a CustomCompoundBondForce with theta = atan2(|a x b|, a.b)
(model.forces), exact near straight angles where OpenMM's angle kernels read theta as pi in single
and mixed precision; the same energy and forces as the CustomAngleForce in double, for every
plasticity option; chosen by run.platform; its rest angles moved by the permanent set."""

from types import SimpleNamespace

import numpy as np
import openmm
import pytest
import reference as ref
from shells import BASE, deformed

from omm_coreshell import build_system, make_context, scene_from_dict
from omm_coreshell.model.forces import (
    COMPOUND_BEND_PLATFORMS,
    GROUPS,
    _bending_force,
    bending_compound_expression,
    bending_expression,
)
from omm_coreshell.model.plasticity import bend_force
from omm_coreshell.run.drivers import PermanentSetReporter

KB = 1e3
YIELD = np.deg2rad(10.0)
PLASTICITY = ("none", "softening", "permanent_set", "torque_halved")

_NAMES = [openmm.Platform.getPlatform(i).getName() for i in range(openmm.Platform.getNumPlatforms())]
_GPUS = [g for g in COMPOUND_BEND_PLATFORMS if g in _NAMES]
GPU_CONFIGS = [(g, p) for g in _GPUS for p in ("single", "mixed", "double")] or [
    pytest.param(("OpenCL", "single"), marks=pytest.mark.skip(reason="no GPU platform (CUDA, OpenCL, HIP)"))
]


def _scene(plasticity, platform):
    """What _bending_force reads of a scene (a plasticity the scene validator may not know yet)."""
    return SimpleNamespace(
        shell=SimpleNamespace(plasticity=plasticity), run=SimpleNamespace(platform=platform)
    )


def _expression_or_skip(plasticity):
    try:
        bending_expression(plasticity)
    except ValueError:
        pytest.skip(f"bending_expression has no {plasticity!r} yet")


def _context(force, n, platform="Reference", precision=None):
    system = openmm.System()
    for _ in range(n):
        system.addParticle(1.0)
    system.addForce(force)
    props = {"Precision": precision} if precision else {}
    return openmm.Context(
        system, openmm.VerletIntegrator(1e-4), openmm.Platform.getPlatformByName(platform), props
    )


def _energy_forces(ctx, x):
    ctx.setPositions(x)
    st = ctx.getState(getEnergy=True, getForces=True)
    return st.getPotentialEnergy()._value, st.getForces(asNumpy=True)._value


def _bent_triple(delta, rng):
    """A triple bent by delta from straight, bonds of length ~1 along a random direction, ~10 sigma
    from the origin; rounded to float32 (what single and mixed precision hold), so that the exact
    angle, from these positions, measures the kernel and not the rounding of the input."""
    u = rng.normal(size=3)
    u /= np.linalg.norm(u)
    w = np.cross(u, rng.normal(size=3))
    w /= np.linalg.norm(w)
    centre = rng.uniform(-10, 10, size=3)
    half = (np.pi - delta) / 2
    x = np.array(
        [centre - u * np.sin(half) - w * np.cos(half), centre, centre + u * np.sin(half) - w * np.cos(half)]
    )
    return x.astype(np.float32).astype(np.float64)


def _exact_theta(x):
    a, b = x[0] - x[1], x[2] - x[1]
    return np.arctan2(np.linalg.norm(np.cross(a, b)), a @ b)


def _one_triple(form, theta0):
    params = {"shell_kb": KB}
    force = _bending_force(
        _scene("none", "OpenCL" if form == "compound" else "Reference"), [[0, 1, 2]], [theta0], params
    )
    assert isinstance(
        force, openmm.CustomCompoundBondForce if form == "compound" else openmm.CustomAngleForce
    )
    return force


#: The largest error of theta (rad) of the compound form; measured (scripts/bench_straight_bend.py,
#: 30 random triples per delta on OpenCL over PoCL): 2.2e-7 in single and mixed (the float rounding
#: of the cross product's components), 1.4e-13 in double.
THETA_TOL = {"single": 5e-7, "mixed": 5e-7, "double": 1e-10}


@pytest.mark.parametrize("delta", [1e-5, 1e-4, 1e-3])
@pytest.mark.parametrize("config", GPU_CONFIGS, ids=lambda c: f"{c[0]}-{c[1]}")
def test_compound_form_is_exact_near_straight(config, delta):
    """theta0 = pi (the study's rest angle on the helices): the force on an end bead is
    kb |theta - pi| / |a|, to kb THETA_TOL / |a| (in single: a relative 5e-2 at delta = 1e-5, 5e-3 at
    1e-4, 5e-4 at 1e-3), where the CustomAngleForce gives no force within 3e-4 rad of pi and 2% too
    little at 1e-3 in single and mixed precision."""
    name, precision = config
    tol = THETA_TOL[precision]
    compound = _context(_one_triple("compound", np.pi), 3, name, precision)
    angle = _context(_one_triple("angle", np.pi), 3, name, precision)
    rng = np.random.default_rng(int(-np.log10(delta)))
    worst_angle = 0.0
    for _ in range(5):
        x = _bent_triple(delta, rng)
        a = np.linalg.norm(x[0] - x[1])
        exact = KB * abs(_exact_theta(x) - np.pi) / a
        _, f = _energy_forces(compound, x)
        assert abs(np.linalg.norm(f[0]) - exact) <= KB * tol / a, (delta, np.linalg.norm(f[0]), exact)
        # perpendicular to the bond, and no net force
        assert abs(f[0] @ (x[0] - x[1])) <= KB * tol
        assert np.abs(f.sum(axis=0)).max() <= 4 * KB * tol
        _, fa = _energy_forces(angle, x)
        worst_angle = max(worst_angle, abs(np.linalg.norm(fa[0]) - exact) * a / KB)
    if precision in ("single", "mixed"):
        assert worst_angle > 20 * tol  # the CustomAngleForce fails here (measured: >= 2.4e-5 rad)


@pytest.mark.parametrize("platform", ["Reference"] + _GPUS)
def test_exactly_straight_compound_is_finite(platform):
    """At theta = pi exactly (a cusp of the unsigned angle when theta0 < pi) the forces are finite."""
    for theta0 in (np.pi, np.pi - 0.05):
        ctx = _context(_one_triple("compound", theta0), 3, platform)
        e, f = _energy_forces(ctx, [[1.0, 2.0, 3.0], [2.0, 2.0, 3.0], [3.0, 2.0, 3.0]])
        assert np.isfinite(f).all() and e == pytest.approx(
            0.5 * KB * (np.pi - theta0) ** 2, rel=1e-5, abs=1e-9
        )


@pytest.fixture(scope="module")
def base(base_built):
    return base_built


@pytest.mark.parametrize("plasticity", PLASTICITY)
def test_compound_equals_angle_in_double(base, plasticity):
    """The two forms at a deformed configuration (angles beyond yield) on Reference: energy and
    forces equal to 1e-10, for every plasticity option."""
    _expression_or_skip(plasticity)
    triples, theta0 = base.lattice.angles, base.rest_angles
    params = {"shell_kb": 50.0} if plasticity == "none" else {"shell_kb": 50.0, "shell_yield": YIELD}
    x = deformed(base)
    assert (np.abs(ref.angle(x, triples) - theta0) > YIELD).sum() > 20
    n = len(x)
    got = {}
    for form, platform in (("compound", "OpenCL"), ("angle", "Reference")):
        force = _bending_force(_scene(plasticity, platform), triples, theta0, params)
        got[form] = _energy_forces(_context(force, n), x)
    (ec, fc), (ea, fa) = got["compound"], got["angle"]
    assert ec == pytest.approx(ea, rel=1e-10) and ea > 0
    assert np.abs(fc - fa).max() <= 1e-10 * np.abs(fa).max()


def test_compound_expression_reuses_the_energy():
    for plasticity in ("none", "softening", "permanent_set"):
        assert bending_compound_expression(plasticity).startswith(bending_expression(plasticity) + ";")


@pytest.mark.parametrize("platform", ["Reference", "CPU", "CUDA", "OpenCL", "HIP"])
def test_builder_picks_the_form_by_run_platform(platform):
    """GPU platforms get the CustomCompoundBondForce, with the CustomAngleForce's name, group, global
    and per-triple parameters and energy; Reference and CPU the CustomAngleForce (exact in double)."""
    force = _bending_force(
        _scene("softening", platform), [[0, 1, 2], [1, 2, 3]], [3.0, 3.1], {"shell_kb": 5.0}
    )
    if platform in ("CUDA", "OpenCL", "HIP"):
        assert isinstance(force, openmm.CustomCompoundBondForce) and force.getNumBonds() == 2
        assert list(map(list, force.getBondParameters(1))) == [[1, 2, 3], [3.1]]
        assert force.getPerBondParameterName(0) == "theta0"
    else:
        assert isinstance(force, openmm.CustomAngleForce) and force.getNumAngles() == 2
        assert force.getPerAngleParameterName(0) == "theta0"
    assert force.getGlobalParameterName(0) == "shell_kb" and force.getGlobalParameterDefaultValue(0) == 5.0


def test_built_gpu_scene_has_the_compound_bend(base):
    """build_system with run.platform = "OpenCL": the "bend" force is the compound form, in the bend
    group, with shell_kb and shell_yield; its energy (on Reference) is the numpy one."""
    scene = scene_from_dict({**BASE, "run": {"platform": "OpenCL"}})
    built = build_system(scene)
    _, bend = bend_force(built.system)
    assert isinstance(bend, openmm.CustomCompoundBondForce) and bend.getName() == "bend"
    assert bend.getForceGroup() == GROUPS["bend"] == built.groups["bend"]
    names = {bend.getGlobalParameterName(i) for i in range(bend.getNumGlobalParameters())}
    assert names == {"shell_kb", "shell_yield"}
    assert bend.getNumBonds() == len(built.lattice.angles)
    x = deformed(built)
    ctx = make_context(built, "Reference")
    ctx.setPositions(x)
    e = ctx.getState(getEnergy=True, groups={GROUPS["bend"]}).getPotentialEnergy()._value
    sh = scene.shell
    expected = ref.bend_energy(
        x,
        built.lattice.angles,
        built.rest_angles,
        sh.bending_stiffness,
        sh.plasticity,
        np.deg2rad(sh.yield_angle),
    ).sum()
    assert e == pytest.approx(expected, rel=1e-10)


def test_permanent_set_moves_the_compound_rest_angles():
    """PermanentSetReporter on the compound form: the set rest angles reach the force and the
    Context (the energy is the numpy one at the new rest angles)."""
    scene = scene_from_dict(
        {
            "shell": {"R0": 2.0, "L0": 8.0, "ks": 2e3, "kb": 50.0, "plasticity": "permanent_set"},
            "walls": {"v": -0.2, "target": 0.85},
            "run": {"platform": "OpenCL"},
        }
    )
    built = build_system(scene)
    reporter = PermanentSetReporter(built)
    assert isinstance(reporter.force, openmm.CustomCompoundBondForce)
    ctx = make_context(built, "Reference")
    rng = np.random.default_rng(5)
    x = built.positions + rng.normal(scale=0.15, size=built.positions.shape)
    ctx.setPositions(x)
    assert reporter.update(ctx, x) > 0
    theta0 = np.array(
        [reporter.force.getBondParameters(i)[1][0] for i in range(reporter.force.getNumBonds())]
    )
    np.testing.assert_array_equal(theta0, reporter.theta0)
    assert not np.array_equal(theta0, built.rest_angles)
    d = ref.angle(x, built.lattice.angles) - theta0
    assert np.abs(d).max() <= YIELD + 1e-12
    e = ctx.getState(getEnergy=True, groups={GROUPS["bend"]}).getPotentialEnergy()._value
    assert e == pytest.approx((0.5 * scene.shell.bending_stiffness * d**2).sum(), rel=1e-10)


@pytest.mark.parametrize("config", GPU_CONFIGS, ids=lambda c: f"{c[0]}-{c[1]}")
def test_built_gpu_scene_forces_agree_with_reference(config):
    """A shell built for a GPU platform (every term, the compound bend): the GPU kernels' forces per
    group equal Reference's at a deformed configuration, to 2e-3 of the largest (single) or 1e-5."""
    name, precision = config
    built = build_system(scene_from_dict({**BASE, "run": {"platform": name, "precision": precision}}))
    x = deformed(built, seed=3)
    ref_ctx, ctx = make_context(built, "Reference"), make_context(built, name, precision)
    for c in (ref_ctx, ctx):
        c.setPositions(x)
    tol = 1e-5 if precision == "double" else 2e-3
    for term, g in built.groups.items():
        fr = ref_ctx.getState(getForces=True, groups={g}).getForces(asNumpy=True)._value
        fp = ctx.getState(getForces=True, groups={g}).getForces(asNumpy=True)._value
        assert np.abs(fp - fr).max() <= tol * max(np.abs(fr).max(), 1e-12) + 1e-9, term
