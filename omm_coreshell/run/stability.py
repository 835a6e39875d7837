"""Is a relaxed state stable?  The lowest eigenvalues of its Hessian, by LOBPCG.

A relaxation stops where the forces vanish, and a saddle has vanishing forces too: a perfect shell
compressed past its buckling load stays straight under a minimiser that never looks along the
buckling mode (docs/protocols.md, "The minimiser").  The quasistatic protocol's random kick makes
the relaxation leave such a saddle sooner or later; this test makes it leave at the first increment
where the saddle exists.

:func:`lowest_curvatures` estimates the lowest eigenvalues of the Hessian H of the potential energy
over the moving beads' coordinates with scipy's LOBPCG (Knyazev 2001), the products H v by central
differences of the forces, (F(x - h v) - F(x + h v)) / (2 h), two force evaluations each on the
Context's platform, h chosen so that no bead moves by more than :data:`STEP` sigma.  The shell's
exact symmetry, the rotation about its axis, can be projected out (:func:`rigid_modes`); its
translations across the axis are zero modes too until it touches the core, and stay in (their Ritz
values come out at +1e-5 to +1e-4, above any instability).  LOBPCG's Ritz values bound the
eigenvalues from above: a negative one proves the state unstable, whatever the number of
iterations; a positive one after a few iterations does not prove it stable (an eigenvalue just
below zero shows as negative only once the iteration has converged towards it).

Cost: ``(iterations + 1) x block`` products, twice that many force evaluations.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

__all__ = ["Curvatures", "lowest_curvatures", "rigid_modes", "STEP"]

#: The largest displacement of a bead in a Hessian-vector product's central difference, in sigma:
#: small enough that the cubic term (h^2 of the third derivative) is negligible, large enough that
#: the forces' rounding (1e-16 of their terms, on the double-precision platforms) is too.
STEP = 1e-4


@dataclass
class Curvatures:
    """The lowest Ritz values of a state's Hessian.

    Parameters
    ----------
    values : ndarray
        The Ritz values, lowest first, in epsilon/sigma^2 (upper bounds of the lowest eigenvalues).
    vectors : ndarray, shape (n_free, 3, len(values))
        Their Ritz vectors over the moving beads, each of unit norm.
    evaluations : int
        Force evaluations spent.
    """

    values: np.ndarray
    vectors: np.ndarray
    evaluations: int

    @property
    def lowest(self) -> float:
        """The lowest Ritz value."""
        return float(self.values[0])


def rigid_modes(positions: np.ndarray, free: np.ndarray, translations: bool = True) -> np.ndarray:
    """The rotation about the z axis and (optionally) the translations along x and y, over the
    moving beads.

    Parameters
    ----------
    positions : ndarray, shape (n, 3)
        All beads' positions.
    free : ndarray of bool, shape (n,)
        The moving beads.
    translations : bool, default True
        Whether the translations are included.  A shell's lowest bending modes have a share of
        translation (a bow whose ends slide on the walls), so projecting the translations out raises
        their Ritz values (measured on the small thick shell: 0.70 for 0.686): the quasistatic test
        leaves them in.

    Returns
    -------
    ndarray, shape (3 n_free, m)
        Orthonormal columns (m <= 3: a mode with no component on the moving beads is left out).
    """
    x = np.asarray(positions)[np.asarray(free, dtype=bool)]
    modes = [np.stack([-x[:, 1], x[:, 0], np.zeros(len(x))], axis=1)]
    if translations:
        for axis in (0, 1):
            t = np.zeros_like(x)
            t[:, axis] = 1.0
            modes.append(t)
    q, r = np.linalg.qr(np.stack([m.ravel() for m in modes], axis=1))
    keep = np.abs(np.diag(r)) > 1e-9 * max(1.0, float(np.abs(r).max()))
    return q[:, keep]


def lowest_curvatures(
    context,
    free: np.ndarray,
    precondition=None,
    constraints: np.ndarray | None = None,
    block: int = 2,
    iterations: int = 30,
    seed=0,
) -> Curvatures:
    """The ``block`` lowest Ritz values of the Hessian at the Context's state (see the module docstring).

    The Context's positions are put back as they were.

    Parameters
    ----------
    context : openmm.Context
        The Context, at the state to test (its parameters as they are: the walls where they are).
    free : ndarray of bool
        The moving beads (:func:`.relax.moving_beads`); the Hessian is over their coordinates.
    precondition : callable, optional
        ``precondition(g)`` for g of shape (n_free, 3): an approximate inverse of H, symmetric
        positive definite (:class:`.precondition.LatticePreconditioner`); LOBPCG's M.
    constraints : ndarray, shape (3 n_free, m), optional
        Directions projected out (:func:`rigid_modes`); None: none.
    block : int, default 2
        How many eigenvalues are sought at once (the shell's lowest modes come in pairs).
    iterations : int, default 30
        LOBPCG iterations.
    seed : int or sequence of int, default 0
        The random starting block's seed (numpy's default_rng): the same seed, the same answer.

    Returns
    -------
    Curvatures
    """
    import scipy.sparse.linalg as spl  # here, not at import: `omm-coreshell run` imports no scipy

    free = np.asarray(free, dtype=bool)
    state = context.getState(getPositions=True)
    x0 = state.getPositions(asNumpy=True)._value.copy()
    n_free = int(free.sum())
    size = 3 * n_free
    if block < 1 or size <= block + (0 if constraints is None else constraints.shape[1]):
        raise ValueError(f"a block of {block} needs more than {size} free coordinates")
    count = [0]

    def forces(dx: np.ndarray) -> np.ndarray:
        y = x0.copy()
        y[free] += dx
        context.setPositions(y)
        count[0] += 1
        return context.getState(getForces=True).getForces(asNumpy=True)._value[free]

    def hessian_times(v):
        v = np.asarray(v, dtype=float).reshape(n_free, 3)
        top = float(np.abs(v).max())
        if top == 0.0:
            return np.zeros(size)
        h = STEP / top
        return ((forces(-h * v) - forces(h * v)) / (2.0 * h)).ravel()

    def hessian_block(V):
        V = np.asarray(V, dtype=float)
        if V.ndim == 1:
            return hessian_times(V)
        return np.stack([hessian_times(V[:, j]) for j in range(V.shape[1])], axis=1)

    a = spl.LinearOperator((size, size), matvec=hessian_times, matmat=hessian_block, dtype=float)
    m = None
    if precondition is not None:

        def apply(v):
            v = np.asarray(v, dtype=float)
            if v.ndim == 1:
                return np.asarray(precondition(v.reshape(n_free, 3))).ravel()
            return np.stack(
                [np.asarray(precondition(v[:, j].reshape(n_free, 3))).ravel() for j in range(v.shape[1])],
                axis=1,
            )

        m = spl.LinearOperator((size, size), matvec=apply, matmat=apply, dtype=float)
    if constraints is not None and constraints.shape[1] == 0:
        constraints = None
    m_constraints = 0 if constraints is None else constraints.shape[1]

    def solve():
        if size - m_constraints < 5 * block:  # too few coordinates for LOBPCG: the dense Hessian
            basis = np.eye(size)
            if constraints is not None:  # an orthonormal basis of the constraints' complement
                q, _ = np.linalg.qr(np.hstack([constraints, np.eye(size)]))
                basis = q[:, m_constraints:size]
            h = basis.T @ hessian_block(basis)
            values, small = np.linalg.eigh(0.5 * (h + h.T))
            return values[:block], basis @ small[:, :block]
        start = np.random.default_rng(seed).normal(size=(size, block))
        with warnings.catch_warnings():
            # "not reaching the requested tolerance": the Ritz values bound the eigenvalues anyway
            warnings.simplefilter("ignore")
            return spl.lobpcg(a, start, M=m, Y=constraints, largest=False, tol=1e-8, maxiter=iterations)

    try:
        values, vectors = solve()
    finally:
        context.setPositions(x0)
    order = np.argsort(values)
    vectors = vectors[:, order]
    vectors /= np.linalg.norm(vectors, axis=0)
    return Curvatures(np.asarray(values)[order], vectors.reshape(n_free, 3, -1), count[0])
