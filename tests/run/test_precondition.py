"""The relaxation's preconditioner: its FFT-and-tridiagonal solve against a sparse solve of the same
matrix built from the lattice's bonds, its fixed-bead block against a dense inverse, and a
preconditioned relaxation against the plain one where the equilibrium is unique."""

import math

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spl

from omm_coreshell import build_system, make_context, scene_from_dict
from omm_coreshell.model.lattice import ShellLattice
from omm_coreshell.run.precondition import SHIFT, LatticePreconditioner, shell_preconditioner
from omm_coreshell.run.relax import relax, residuals


def _matrix(lattice, ks, shift=SHIFT):
    """ks (Lap + c I) of the lattice's bond graph, from its bond list."""
    n, b = lattice.n_beads, lattice.bonds
    a = sp.coo_matrix((np.ones(len(b)), (b[:, 0], b[:, 1])), shape=(n, n))
    a = (a + a.T).tocsr()
    assert a.max() == 1  # no bond listed twice
    lap = sp.diags(np.asarray(a.sum(axis=1)).ravel()) - a
    return (ks * (lap + shift * sp.identity(n))).tocsc()


@pytest.mark.parametrize("n_per_ring, n_rings", [(12, 9), (13, 8), (31, 2), (40, 51)])
def test_the_solve_is_the_inverse_of_the_bond_graph_s_shifted_laplacian(n_per_ring, n_rings):
    """Even and odd beads per ring and rings (the odd rings' half-bead rotation), two rings only."""
    lattice = ShellLattice(n_per_ring, n_rings, R0=n_per_ring / (2 * math.pi))
    g = np.random.default_rng(n_per_ring).normal(size=(lattice.n_beads, 3))
    p = LatticePreconditioner(lattice, ks=300.0)
    expected = spl.spsolve(_matrix(lattice, 300.0), g)
    assert np.allclose(p(g), expected, rtol=1e-10, atol=1e-12 * np.abs(expected).max())


def test_with_fixed_beads_it_is_the_free_block_of_the_inverse():
    """A symmetric positive definite operator on the free beads: (P^-1)_ff, as a dense inverse gives."""
    lattice = ShellLattice(10, 7, R0=10 / (2 * math.pi))
    free = np.ones(lattice.n_beads, dtype=bool)
    lo, hi = lattice.end_rings
    free[lo] = free[hi] = False
    g = np.random.default_rng(3).normal(size=(int(free.sum()), 3))
    inverse = np.linalg.inv(_matrix(lattice, 1.0).toarray())
    got = LatticePreconditioner(lattice, ks=1.0, free=free)(g)
    assert np.allclose(got, inverse[np.ix_(free, free)] @ g, rtol=1e-10, atol=1e-13)


def test_bad_settings_are_refused():
    lattice = ShellLattice(10, 7, R0=2.0)
    with pytest.raises(ValueError, match="ks > 0"):
        LatticePreconditioner(lattice, ks=0.0)
    with pytest.raises(ValueError, match="shift > 0"):
        LatticePreconditioner(lattice, ks=1.0, shift=0.0)
    with pytest.raises(ValueError, match="ks > 0"):
        LatticePreconditioner(lattice, ks=float("nan"))


def test_a_preconditioned_relaxation_reaches_the_plain_one_s_equilibrium_in_fewer_evaluations():
    """A shell pushed into its walls on the elastic branch, where the equilibrium is unique: the
    preconditioned L-BFGS and the plain one stop at the same state (to the tolerance over the
    softest stiffness the lattice has, ks c) with every bead's force below the tolerance, the
    preconditioned one with fewer force evaluations."""
    scene = scene_from_dict(
        {
            "shell": {"R0": 4.0, "L0": 16.0, "t": 0.46, "excluded_volume": False},
            "walls": {"v": -0.05, "target": 0.95},
            "dynamics": {"temperature": 0.0},
            "run": {"platform": "Reference"},
        }
    )
    built = build_system(scene)
    ctx = make_context(built)
    tol = 1e-3
    z = built.wall_z0[1] - 0.35 - 0.005 * built.lattice.length
    states = []
    for precondition in (None, shell_preconditioner(built, ctx)):
        ctx.setParameter("wall_moving_z", z)
        ctx.setPositions(built.positions)
        r = relax(ctx, tol, precondition=precondition)
        f = ctx.getState(getForces=True).getForces(asNumpy=True)._value
        assert r.converged and residuals(f)[0] <= tol
        states.append((r, ctx.getState(getPositions=True).getPositions(asNumpy=True)._value))
    (plain, x_plain), (pre, x_pre) = states
    assert np.abs(x_pre - x_plain).max() < 2 * tol / (SHIFT * scene.shell.ks) + 1e-6
    assert pre.energy == pytest.approx(plain.energy, rel=1e-9)
    assert pre.evaluations < plain.evaluations
