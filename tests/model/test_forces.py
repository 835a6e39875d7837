"""Every force term against an independent numpy computation and a central
finite difference of the energy, on every platform present."""

import numpy as np
import pytest
import reference as ref
from shells import built_on, deformed

from omm_coreshell import make_context
from omm_coreshell.model.forces import GROUPS


def context_for(built, platform, x):
    """A Context of ``built`` (or of its scene built for the platform, where its forces are not right
    there: on a GPU, the Custom forces with the compound bend) at ``x``."""
    name, precision = platform
    ctx = make_context(built_on(built, name), name, precision)
    ctx.setPositions(x)
    return ctx


def group_energy(ctx, group):
    return ctx.getState(getEnergy=True, groups={group}).getPotentialEnergy()._value


def group_forces(ctx, group):
    return ctx.getState(getForces=True, groups={group}).getForces(asNumpy=True)._value


def tolerance(platform):
    """Relative tolerance: double on Reference; 1e-6 for GPU-kernel double (PoCL's OpenCL double
    measured 1.1e-7 on the stretching energy); single and mixed (the CPU platform is mixed)."""
    name, precision = platform
    if name == "Reference":
        return 1e-9
    return 1e-6 if precision == "double" else 2e-4


def numpy_energies(built, x, z_fixed, z_moving):
    s = built.scene
    sh = s.shell
    lat = built.lattice
    e_fixed, e_moving = ref.wall_energy(x, z_fixed, z_moving, s.walls.epsilon, s.walls.sigma)
    return {
        "stretch": ref.stretch_energy(x, lat.bonds, built.rest_lengths, sh.ks).sum(),
        "bend": ref.bend_energy(
            x, lat.angles, built.rest_angles, sh.bending_stiffness, sh.plasticity, np.deg2rad(sh.yield_angle)
        ).sum(),
        "wca": ref.wca_pair_energy(x, lat.bonds, sh.wca_epsilon, sh.wca_sigma),
        "core": ref.core_energy(x, s.core.R_in, s.core.epsilon, s.core.sigma).sum(),
        "wall_fixed": e_fixed.sum(),
        "wall_moving": e_moving.sum(),
    }


@pytest.fixture(scope="module")
def built(base_built):
    return base_built


def test_configuration_exercises_every_term(built):
    """The test configuration reaches the yield, the WCA range, the core and both walls."""
    x = deformed(built)
    theta = ref.angle(x, built.lattice.angles)
    assert (np.abs(theta - built.rest_angles) > np.deg2rad(10)).sum() > 20
    e = numpy_energies(built, x, x[:, 2].min() - 0.3, x[:, 2].max() + 0.3)
    assert all(v > 0 for v in e.values()), e


def test_energies_match_numpy(built, platform):
    x = deformed(built)
    z_fixed, z_moving = x[:, 2].min() - 0.3, x[:, 2].max() + 0.3
    ctx = context_for(built, platform, x)
    ctx.setParameter("wall_fixed_z", z_fixed)
    ctx.setParameter("wall_moving_z", z_moving)
    expected = numpy_energies(built, x, z_fixed, z_moving)
    for name, e in expected.items():
        got = group_energy(ctx, GROUPS[name])
        assert got == pytest.approx(e, rel=tolerance(platform), abs=1e-6), name


@pytest.mark.parametrize("term", ["stretch", "bend", "wca", "core", "wall_fixed", "wall_moving"])
def test_forces_are_minus_energy_gradient(built, term):
    """Central finite difference of the Reference energy at 12 random coordinates."""
    x = deformed(built, seed=1)
    ctx = context_for(built, ("Reference", None), x)
    ctx.setParameter("wall_fixed_z", x[:, 2].min() - 0.3)
    ctx.setParameter("wall_moving_z", x[:, 2].max() + 0.3)
    g = GROUPS[term]
    f = group_forces(ctx, g)
    # the coordinates with the largest forces of this term, plus random ones
    mag = np.abs(f).ravel()
    picks = np.concatenate(
        [np.argsort(mag)[-6:], np.random.default_rng(2).choice(mag.size, 6, replace=False)]
    )
    h = 1e-5
    for k in picks:
        i, c = divmod(int(k), 3)
        xp, xm = x.copy(), x.copy()
        xp[i, c] += h
        xm[i, c] -= h
        ctx.setPositions(xp)
        ep = group_energy(ctx, g)
        ctx.setPositions(xm)
        em = group_energy(ctx, g)
        fd = -(ep - em) / (2 * h)
        assert f[i, c] == pytest.approx(fd, rel=1e-5, abs=1e-5 * max(1.0, np.abs(f).max())), (term, i, c)


def test_platform_forces_agree_with_reference(built, platform):
    x = deformed(built, seed=3)
    ref_ctx = context_for(built, ("Reference", None), x)
    ctx = context_for(built, platform, x)
    for name, g in built.groups.items():
        fr, fp = group_forces(ref_ctx, g), group_forces(ctx, g)
        scale = max(np.abs(fr).max(), 1e-12)
        assert np.abs(fp - fr).max() <= 10 * tolerance(platform) * scale + 1e-9, name
