"""Lattice coordinates: analytic deformations of the built shell are read back exactly."""

import numpy as np
import pytest

from omm_coreshell.analysis.shape import (
    grid,
    lattice_coordinates,
    lattice_triangles,
    material_axial,
    ring_means,
)
from omm_coreshell.model.lattice import ShellLattice

LAT = ShellLattice(n_per_ring=25, n_rings=12, R0=4.0)


def test_undeformed_shell():
    sh = lattice_coordinates(LAT.positions(), LAT)
    assert sh.r.shape == sh.dphi.shape == sh.z.shape == (12, 25)
    assert np.allclose(sh.r, 4.0) and np.allclose(sh.dphi, 0, atol=1e-12)
    assert np.allclose(sh.z, material_axial(LAT)[:, None])


def test_grid_is_ring_by_bead():
    values = np.arange(LAT.n_beads)
    g = grid(values, LAT)
    j, i = 7, 13
    assert g[j, i] == j * LAT.n_per_ring + i


@pytest.mark.parametrize("alpha", [0.3, -2.0, 3 * np.pi / 2])
def test_rotated_scaled_twisted_shell(alpha):
    # r -> 1.1 r, z -> 0.9 z + 0.5, each ring rotated by alpha + 0.05 j, axis moved to (1, -2)
    x0 = LAT.positions()
    twist = alpha + 0.05 * LAT.ring
    c, s = np.cos(twist), np.sin(twist)
    x = np.column_stack(
        [
            1.1 * (c * x0[:, 0] - s * x0[:, 1]) + 1.0,
            1.1 * (s * x0[:, 0] + c * x0[:, 1]) - 2.0,
            0.9 * x0[:, 2] + 0.5,
        ]
    )
    sh = lattice_coordinates(x, LAT, center=(1.0, -2.0))
    assert np.allclose(sh.r, 4.4)
    expected = np.angle(np.exp(1j * grid(twist, LAT)))  # wrapped into (-pi, pi]
    assert np.allclose(sh.dphi, expected)
    assert np.allclose(sh.z, 0.9 * material_axial(LAT)[:, None] + 0.5)
    assert np.allclose(sh.w, 0.4)
    # the centroid finds the moved axis by itself
    assert np.allclose(lattice_coordinates(x, LAT, center="centroid").r, 4.4)


def test_frame_stack_matches_single_frames():
    rng = np.random.default_rng(0)
    xs = LAT.positions()[None] + rng.normal(0, 0.1, (3, LAT.n_beads, 3))
    sh = lattice_coordinates(xs, LAT)
    assert sh.r.shape == (3, 12, 25)
    for f in range(3):
        one = lattice_coordinates(xs[f], LAT)
        assert (
            np.allclose(sh.r[f], one.r) and np.allclose(sh.dphi[f], one.dphi) and np.allclose(sh.z[f], one.z)
        )
    assert np.allclose(ring_means(sh.r)[1], lattice_coordinates(xs[1], LAT).r.mean(axis=1))


def test_radial_bump_is_read_where_it_was_put():
    x = LAT.positions()
    bead = LAT.index(5, 2 * 7 + 1)
    x[bead, :2] *= 1.25
    sh = lattice_coordinates(x, LAT)
    j, i = np.unravel_index(np.argmax(sh.r), sh.r.shape)
    assert (j * LAT.n_per_ring + i) == bead and sh.r[j, i] == pytest.approx(5.0)


def test_triangles_are_made_of_bonds():
    tri = lattice_triangles(LAT)
    assert tri.shape == (2 * LAT.n_per_ring * (LAT.n_rings - 1), 3)
    bonds = {tuple(sorted(b)) for b in LAT.bonds.tolist()}
    for a, b, c in tri.tolist():
        assert {tuple(sorted(p)) for p in ((a, b), (b, c), (a, c))} <= bonds
    # every bond of the lattice is in some triangle
    edges = {tuple(sorted(p)) for t in tri.tolist() for p in ((t[0], t[1]), (t[1], t[2]), (t[0], t[2]))}
    assert edges == bonds
    # the flat map leaves out the triangles across the seam, and only those
    flat = lattice_triangles(LAT, wrap=False)
    phi = LAT.reference_angle
    assert len(flat) < len(tri)
    assert np.all(np.ptp(phi[flat], axis=1) < np.pi)
