"""Is a relaxed state stable?  The lowest eigenvalues of its Hessian, by LOBPCG.

A relaxation stops where the forces vanish, and a saddle has vanishing forces too: a perfect shell
compressed past its buckling load stays straight under a minimiser that never looks along the
buckling mode (docs/protocols.md, "The minimiser").  The quasistatic protocol's random kick makes
the relaxation leave such a saddle sooner or later; this test makes it leave at the first increment
where the saddle exists.

:func:`lowest_curvatures` estimates the lowest eigenvalues of the Hessian H of the potential energy
over the moving beads' coordinates with scipy's LOBPCG (Knyazev 2001), the products H v by central
differences of the forces, (F(x - h v) - F(x + h v)) / (2 h), two force evaluations each on the
Context's platform, h chosen so that no bead moves by more than :data:`STEP` sigma.

The shell's symmetries are null directions of H that would take the block's places: the rotation
about the axis always, the translations across it until the shell touches the core (the walls are
planes).  :func:`zero_modes` finds which of the three are null at the state (|H v| at most
:data:`NULL` |v|: exactly 0 for a free translation, the residual forces' size for the rotation) and
LOBPCG works in their orthogonal complement.  That loses nothing: H is symmetric, so its other
eigenvectors are orthogonal to its null vectors (measured on the small thick shell: the bending
pair's converged Ritz values are 0.6863 and 0.2718 with and without the projection, at L/L0 = 0.980
and 0.978).  A mode that is not null (a translation pressed against the core; the supports of a
toy) is left in.

LOBPCG's Ritz values bound the eigenvalues from above (in the complement too, by Courant-Fischer):
a negative one proves the state unstable, whatever the number of iterations; a positive one after
a few iterations does not prove it stable (an eigenvalue just below zero shows as negative only once
the iteration has converged towards it).

Cost: 2 evaluations per candidate null mode, then ``(iterations + 1) x block`` products, two
evaluations each.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

__all__ = ["Curvatures", "lowest_curvatures", "zero_modes", "STEP", "NULL"]

#: The largest displacement of a bead in a Hessian-vector product's central difference, in sigma:
#: small enough that the cubic term (h^2 of the third derivative) is negligible, large enough that
#: the forces' rounding (1e-16 of their terms, on the double-precision platforms) is too.
STEP = 1e-4
#: A candidate symmetry is a null direction of H where |H v| <= NULL |v|, in epsilon/sigma^2: a
#: free translation gives 0, the rotation the residual forces over the radius (below 1e-3 for a
#: tolerance of 0.01 and R0 >= 10), a translation pressed against the core or a held support the
#: contact's stiffness, orders of magnitude above.
NULL = 1e-2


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
        Force evaluations spent (the null modes' included).
    constraints : int
        How many null modes were projected out.
    """

    values: np.ndarray
    vectors: np.ndarray
    evaluations: int
    constraints: int = 0

    @property
    def lowest(self) -> float:
        """The lowest Ritz value."""
        return float(self.values[0])


class _Hessian:
    """H v by central differences of the Context's forces about its present positions."""

    def __init__(self, context, free: np.ndarray):
        self.context = context
        self.free = np.asarray(free, dtype=bool)
        self.x0 = context.getState(getPositions=True).getPositions(asNumpy=True)._value.copy()
        self.n_free = int(self.free.sum())
        self.size = 3 * self.n_free
        self.evaluations = 0

    def _forces(self, dx: np.ndarray) -> np.ndarray:
        y = self.x0.copy()
        y[self.free] += dx
        self.context.setPositions(y)
        self.evaluations += 1
        return self.context.getState(getForces=True).getForces(asNumpy=True)._value[self.free]

    def times(self, v) -> np.ndarray:
        v = np.asarray(v, dtype=float).reshape(self.n_free, 3)
        top = float(np.abs(v).max())
        if top == 0.0:
            return np.zeros(self.size)
        h = STEP / top
        return ((self._forces(-h * v) - self._forces(h * v)) / (2.0 * h)).ravel()

    def times_block(self, V) -> np.ndarray:
        V = np.asarray(V, dtype=float)
        if V.ndim == 1:
            return self.times(V)
        return np.stack([self.times(V[:, j]) for j in range(V.shape[1])], axis=1)

    def restore(self) -> None:
        self.context.setPositions(self.x0)


def _symmetries(x: np.ndarray) -> list[np.ndarray]:
    """The rotation about the z axis and the translations along x and y of positions x (n, 3)."""
    rotation = np.stack([-x[:, 1], x[:, 0], np.zeros(len(x))], axis=1)
    out = [rotation]
    for axis in (0, 1):
        t = np.zeros_like(x)
        t[:, axis] = 1.0
        out.append(t)
    return out


def _orthonormal(columns: list[np.ndarray], size: int) -> np.ndarray:
    if not columns:
        return np.zeros((size, 0))
    q, r = np.linalg.qr(np.stack([c.ravel() for c in columns], axis=1))
    keep = np.abs(np.diag(r)) > 1e-9 * max(1.0, float(np.abs(r).max()))
    return q[:, keep]


def zero_modes(context, free: np.ndarray) -> tuple[np.ndarray, int]:
    """Which of the rotation about the z axis and the translations along x and y are null
    directions of the Hessian at the Context's state (see the module docstring).

    Parameters
    ----------
    context : openmm.Context
        The Context, at the state (its positions are put back).
    free : ndarray of bool
        The moving beads.

    Returns
    -------
    modes : ndarray, shape (3 n_free, m)
        The null ones, orthonormal (m <= 3; a mode with no component on the moving beads is left out).
    evaluations : int
        Force evaluations spent (two per candidate).
    """
    h = _Hessian(context, free)
    try:
        return _null_modes(h), h.evaluations
    finally:
        h.restore()


def _null_modes(h: _Hessian) -> np.ndarray:
    null = []
    for v in _symmetries(h.x0[h.free]):
        norm = float(np.linalg.norm(v))
        if norm > 0 and np.linalg.norm(h.times(v)) <= NULL * norm:
            null.append(v)
    return _orthonormal(null, h.size)


def lowest_curvatures(
    context,
    free: np.ndarray,
    precondition=None,
    project_null: bool = True,
    block: int = 2,
    iterations: int = 40,
    seed=0,
    start: np.ndarray | None = None,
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
    project_null : bool, default True
        Whether the null symmetries (:func:`zero_modes`) are projected out.
    block : int, default 2
        How many eigenvalues are sought at once (the shell's lowest modes come in pairs).
    iterations : int, default 40
        LOBPCG iterations.
    seed : int or sequence of int, default 0
        The random starting block's seed (numpy's default_rng): the same seed, the same answer.
    start : ndarray, shape (n_free, 3, block), optional
        The starting block instead (the Ritz vectors of a nearby state: a warm start, which carries
        the iteration on from one state to the next).

    Returns
    -------
    Curvatures
    """
    import scipy.sparse.linalg as spl  # here, not at import: `omm-coreshell run` imports no scipy

    h = _Hessian(context, free)
    size, n_free = h.size, h.n_free
    if start is not None and np.shape(start) != (n_free, 3, block):
        raise ValueError(f"start has shape {np.shape(start)}, not {(n_free, 3, block)}")
    try:
        constraints = _null_modes(h) if project_null else None
    finally:
        h.restore()
    m_constraints = 0 if constraints is None else constraints.shape[1]
    if m_constraints == 0:
        constraints = None
    if block < 1 or size <= block + m_constraints:
        raise ValueError(f"a block of {block} needs more than {size - m_constraints} free coordinates")
    a = spl.LinearOperator((size, size), matvec=h.times, matmat=h.times_block, dtype=float)
    m = None
    if precondition is not None:

        def apply(v):
            v = np.asarray(v, dtype=float)
            if v.ndim == 1:
                return np.asarray(precondition(v.reshape(n_free, 3))).ravel()
            columns = [precondition(v[:, j].reshape(n_free, 3)) for j in range(v.shape[1])]
            return np.stack([np.asarray(c).ravel() for c in columns], axis=1)

        m = spl.LinearOperator((size, size), matvec=apply, matmat=apply, dtype=float)

    def solve():
        if size - m_constraints < 5 * block:  # too few coordinates for LOBPCG: the dense Hessian
            basis = np.eye(size)
            if constraints is not None:  # an orthonormal basis of the constraints' complement
                q, _ = np.linalg.qr(np.hstack([constraints, np.eye(size)]))
                basis = q[:, m_constraints:size]
            projected = basis.T @ h.times_block(basis)
            values, small = np.linalg.eigh(0.5 * (projected + projected.T))
            return values[:block], basis @ small[:, :block]
        if start is None:
            x = np.random.default_rng(seed).normal(size=(size, block))
        else:
            x = np.asarray(start, dtype=float).reshape(size, block).copy()
        with warnings.catch_warnings():
            # "not reaching the requested tolerance": the Ritz values bound the eigenvalues anyway
            warnings.simplefilter("ignore")
            return spl.lobpcg(a, x, M=m, Y=constraints, largest=False, tol=1e-8, maxiter=iterations)

    try:
        values, vectors = solve()
    finally:
        h.restore()
    order = np.argsort(values)
    vectors = vectors[:, order]
    vectors /= np.linalg.norm(vectors, axis=0)
    return Curvatures(np.asarray(values)[order], vectors.reshape(n_free, 3, -1), h.evaluations, m_constraints)
