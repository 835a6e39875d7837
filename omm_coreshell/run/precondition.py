"""A preconditioner for relaxing the shell: the inverse of its bond graph's Laplacian, solved exactly
by an FFT round the rings and a tridiagonal solve along the axis.

Why.  The shell's stiffness matrix spans stretching (ks, every bond) down to the bending of the
whole shell (kb over its length to the fourth power), so an unpreconditioned L-BFGS needs of the
order of the number of rings squared iterations on the soft modes (measured: 6,000 to 28,000
evaluations for one increment of 1e-3 to 5e-4 of L/L0 on the bent thick shells at half and full
size).  Preconditioning by P = ks (Lap + c I), with Lap the graph Laplacian of the lattice's
bonds, removes the stretching's share of that spread: the long-wavelength modes are no longer
k^2 times softer than the short ones in P^-1 H than they are in H.  The same idea is ASE's ``Exp``
preconditioner for atomistic relaxations (Packwood et al., J. Chem. Phys. 144, 164109, 2016), whose
P is a Laplacian of the neighbour graph weighted by distance.

How.  Bead (j, i) of the lattice (ring j, i-th bead of the ring, index j N + i, ring j rotated by
half a bead when j is odd) has two neighbours on its ring (i +- 1) and two on each neighbouring ring
(at half a bead either side).  Taken round the ring at its own azimuth, a Fourier mode theta of
the rings is decoupled from every other: the ring couplings give 2 - 2 cos(theta) on the diagonal
and each neighbouring ring couples with -2 cos(theta / 2), the same for every ring.  Each mode is
then a real symmetric tridiagonal system along the axis (the end rings have two neighbours fewer),
factored once (LAPACK ``dpttrf``) and solved at each use (``dpttrs``).  The solve is exact for the
whole lattice (tests/run/test_precondition.py checks it against a sparse solve of the same matrix);
with fixed beads the preconditioner is the free beads' block of P^-1, still symmetric positive
definite.
"""

from __future__ import annotations

import numpy as np

__all__ = ["LatticePreconditioner", "SHIFT", "shell_preconditioner"]

#: c of P = ks (Lap + c I): the shift that makes P invertible (Lap's null space is the rigid
#: translation).  Measured on the half-size bent shell: 1e-1, 1e-2 and 1e-3 took 1,556, 1,342 and
#: 1,401 evaluations for the same increment (the unpreconditioned L-BFGS 6,162).
SHIFT = 1e-2


class LatticePreconditioner:
    """``P^-1 g`` for P = ks (Lap + c I) of a shell lattice (see the module docstring).

    Parameters
    ----------
    lattice : ShellLattice
        The lattice (its rings and beads per ring; its bonds are the ones the solve assumes).
    ks : float
        The stretching stiffness (P's scale), in epsilon/sigma^2.
    free : ndarray of bool, optional
        The beads that move, over all beads; default all.  The gradient given to :meth:`__call__`
        is over the free beads only, as the relaxation holds it.
    shift : float, default SHIFT
        c.
    """

    def __init__(self, lattice, ks: float, free: np.ndarray | None = None, shift: float = SHIFT):
        import scipy.fft  # here, not at import: `omm-coreshell run` imports no scipy
        from scipy.linalg import lapack

        if not (ks > 0 and shift > 0):  # NaN too
            raise ValueError(f"need ks > 0 and shift > 0, got {ks} and {shift}")
        self.n_rings, self.n_per_ring = int(lattice.n_rings), int(lattice.n_per_ring)
        self.n_beads = self.n_rings * self.n_per_ring
        self.free = None if free is None or np.all(free) else np.asarray(free, dtype=bool)
        self.scale = 1.0 / float(ks)
        theta = 2.0 * np.pi * np.arange(self.n_per_ring // 2 + 1) / self.n_per_ring
        odd = np.arange(self.n_rings) % 2
        # the rotation of each ring's transform to its own azimuth (odd rings sit half a bead on)
        self.phase = np.exp(-0.5j * np.outer(odd, theta))[:, :, None]
        degree = np.full(self.n_rings, 6.0)
        degree[[0, -1]] -= 2.0
        if self.n_rings == 1:
            degree[:] = 2.0
        self.factors = []
        for t in theta:
            along = np.full(self.n_rings - 1, -2.0 * np.cos(t / 2))
            d, e, info = lapack.dpttrf(degree + shift - 2.0 * np.cos(t), along)
            if info != 0:  # cannot happen for shift > 0: the matrix is diagonally dominant
                raise np.linalg.LinAlgError(f"the preconditioner's mode {t} is not positive definite")
            self.factors.append((d, e))
        self._rfft, self._irfft, self._solve = scipy.fft.rfft, scipy.fft.irfft, lapack.dpttrs

    def __call__(self, g: np.ndarray) -> np.ndarray:
        """P^-1 g.

        Parameters
        ----------
        g : ndarray, shape (n_free, 3)
            A gradient over the free beads (all beads when there are no fixed ones).

        Returns
        -------
        ndarray, shape (n_free, 3)
        """
        if self.free is not None:
            full = np.zeros((self.n_beads, 3))
            full[self.free] = g
            g = full
        R, N = self.n_rings, self.n_per_ring
        q = self._rfft(g.reshape(R, N, 3), axis=1) * self.phase
        out = np.empty_like(q)
        for m, (d, e) in enumerate(self.factors):
            x, _ = self._solve(d, e, np.ascontiguousarray(q[:, m, :]).view(float))
            out[:, m, :] = np.ascontiguousarray(x).view(complex)
        x = self._irfft(out * np.conj(self.phase), n=N, axis=1).reshape(-1, 3)
        x *= self.scale
        return x[self.free] if self.free is not None else x


def shell_preconditioner(built, context) -> LatticePreconditioner:
    """The preconditioner of a built shell's Context (its lattice, ks and moving beads).

    Parameters
    ----------
    built : BuiltSystem
        The system.
    context : openmm.Context
        Its Context (the beads with mass 0 stay where they are).

    Returns
    -------
    LatticePreconditioner
    """
    from .relax import moving_beads

    free = moving_beads(context)
    if len(free) != built.lattice.n_beads:
        raise ValueError(f"the Context has {len(free)} particles, the lattice {built.lattice.n_beads} beads")
    return LatticePreconditioner(built.lattice, built.scene.shell.ks, free)
