"""The undeformed shell: counts, neighbours, zero energy and zero force."""

import math

import numpy as np
import pytest
from shells import built_on

from omm_coreshell import build_system, make_context, scene_from_dict
from omm_coreshell.model.lattice import RING, ShellLattice, angles_of, distances_of


@pytest.fixture(scope="module", params=[(3.0, 8.0), (5.5, 12.0)], ids=["R3", "R5.5"])
def built(request):
    R0, L0 = request.param
    return build_system(
        scene_from_dict(
            {
                "shell": {"R0": R0, "L0": L0, "plasticity": "softening"},
                "core": {"R_in": R0 - 1.0},
                "walls": {"v": -0.01, "target": 0.9},
                "dynamics": {"temperature": 0.0},
            }
        )
    )


def test_counts(built):
    lat, s = built.lattice, built.scene.shell
    N, M = s.n_per_ring, s.n_rings
    assert N == round(2 * math.pi * s.R0)
    assert built.system.getNumParticles() == N * M
    assert len(lat.bonds) == N * M + 2 * N * (M - 1)
    assert len(lat.angles) == N * M + 2 * N * (M - 2)
    assert built.topology.getNumBonds() == len(lat.bonds)
    assert len(np.unique(np.sort(lat.bonds, axis=1), axis=0)) == len(lat.bonds)


def test_every_interior_bead_has_six_neighbours(built):
    lat = built.lattice
    degree = np.bincount(lat.bonds.ravel(), minlength=lat.n_beads)
    interior = (lat.ring > 0) & (lat.ring < lat.n_rings - 1)
    assert (degree[interior] == 6).all()
    assert (degree[~interior] == 4).all()
    # neighbours are the nearest beads: bonds all about a0 long, every bead closer than 1.2 a0 is bonded
    x = built.positions
    r = distances_of(x, lat.bonds)
    assert r.min() > 0.95 and r.max() < 1.05
    d = np.linalg.norm(x[:, None] - x[None], axis=-1)
    near = (d < 1.2) & (d > 0)
    assert near.sum() == 2 * len(lat.bonds)


def test_lattice_lines(built):
    lat, x = built.lattice, built.positions
    theta = angles_of(x, lat.angles)
    ring = lat.angle_family == RING
    assert theta[ring] == pytest.approx(np.pi - 2 * np.pi / lat.n_per_ring)
    # helices at +-60 degrees: each triple's ends are 2 rings apart and nearly collinear
    dz = x[lat.angles[~ring, 2], 2] - x[lat.angles[~ring, 0], 2]
    assert dz == pytest.approx(2 * lat.ring_spacing)
    assert (theta[~ring] > np.pi - 0.2).all() and (theta[~ring] < np.pi).all()


def test_study_rest_angles_limit():
    lat = ShellLattice(n_per_ring=126, n_rings=5, R0=20.0)
    th = lat.study_rest_angles()
    ring = lat.angle_family == RING
    assert th[~ring] == pytest.approx(np.pi)
    # the study's ring angle is the polygon angle in the limit of a0 = 2 pi R0 / N
    assert th[ring][0] == pytest.approx(np.pi - 2 * np.pi / lat.n_per_ring, rel=1e-4)


def test_undeformed_shell_has_zero_energy_and_force(built, platform):
    name, precision = platform
    ctx = make_context(built_on(built, name), name, precision)
    for group_name, g in built.groups.items():
        st = ctx.getState(getEnergy=True, getForces=True, groups={g})
        f = np.abs(st.getForces(asNumpy=True)._value).max()
        e = st.getPotentialEnergy()._value
        # Reference and CPU (custom bonded forces in double): round-off only.  GPU kernels store
        # positions in float32 in single and mixed: ks = 2e5 times ~1e-6 sigma of rounding gives ~0.3;
        # PoCL's OpenCL "double" measured 4e-3 (its double rsqrt is not exact).
        f_tol = {None: 1e-6, "double": 1e-2}.get(precision, 1.0)
        assert abs(e) < (1e-12 if precision is None else 1e-6) * built.lattice.n_beads, group_name
        assert f < f_tol, (group_name, f)
