"""The triangular lattice wrapped on a cylinder: beads, bonds and lattice lines.

Pure numpy, no OpenMM.  Bead ``(ring j, position i)`` has index ``j*N + i``;
ring ``j`` lies at ``z = j h`` with ``h = a0 sqrt(3)/2`` and is rotated by half
a bead when ``j`` is odd.  In "half-bead" columns ``u = 2 i + (j % 2)`` the
six neighbours of ``(j, u)`` are ``(j, u +- 2)`` and ``(j +- 1, u +- 1)``.

The three lattice lines through a bead are the ring (family 0) and the two
helices at +-60 degrees to it (families 1 and 2); a bending angle is every
triple of consecutive beads on one line.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

__all__ = ["ShellLattice", "RING", "HELIX_PLUS", "HELIX_MINUS", "angles_of", "distances_of"]

RING, HELIX_PLUS, HELIX_MINUS = 0, 1, 2


def distances_of(positions: np.ndarray, pairs: np.ndarray) -> np.ndarray:
    """Distance |x_j - x_i| between the two beads of each pair.

    Parameters
    ----------
    positions : ndarray, shape (n_beads, 3)
        Bead positions in sigma.
    pairs : ndarray of int, shape (n, 2)
        Bead index pairs (i, j).

    Returns
    -------
    ndarray, shape (n,)
        The pair distances, in the units of ``positions`` (sigma).
    """
    d = positions[pairs[:, 1]] - positions[pairs[:, 0]]
    return np.sqrt(np.einsum("ij,ij->i", d, d))


def angles_of(positions: np.ndarray, triples: np.ndarray) -> np.ndarray:
    """Angle at the middle bead of each triple, in radians.

    Computed as atan2(|u x w|, u . w), with u and w the vectors from the middle bead to the first and
    the last, which keeps full precision near 0 and pi.

    Parameters
    ----------
    positions : ndarray, shape (n_beads, 3)
        Bead positions in sigma.
    triples : ndarray of int, shape (n, 3)
        Bead index triples (previous, centre, next).

    Returns
    -------
    ndarray, shape (n,)
        The angle at the centre bead of each triple, in radians, in [0, pi].
    """
    u = positions[triples[:, 0]] - positions[triples[:, 1]]
    w = positions[triples[:, 2]] - positions[triples[:, 1]]
    c = np.cross(u, w)
    return np.arctan2(np.sqrt(np.einsum("ij,ij->i", c, c)), np.einsum("ij,ij->i", u, w))


@dataclass(frozen=True)
class ShellLattice:
    """A cylinder of ``n_rings`` rings of ``n_per_ring`` beads, radius ``R0``, spacing ``a0``.

    Parameters
    ----------
    n_per_ring : int
        Beads per ring, N.
    n_rings : int
        Number of rings, M.
    R0 : float
        Radius of the built cylinder, in sigma.
    a0 : float, default 1.0
        Bead spacing (bond rest length of the built lattice), in sigma.
    """

    n_per_ring: int
    n_rings: int
    R0: float
    a0: float = 1.0

    @property
    def n_beads(self) -> int:
        """Number of beads, N*M."""
        return self.n_per_ring * self.n_rings

    @property
    def ring_spacing(self) -> float:
        """Axial distance h = a0 sqrt(3)/2 between consecutive rings, in sigma."""
        return self.a0 * np.sqrt(3.0) / 2.0

    @property
    def length(self) -> float:
        """Axial length (M - 1) h of the built shell, in sigma."""
        return (self.n_rings - 1) * self.ring_spacing

    @cached_property
    def ring(self) -> np.ndarray:
        """Ring index j of each bead, shape=(n_beads,)."""
        return np.repeat(np.arange(self.n_rings), self.n_per_ring)

    @cached_property
    def column(self) -> np.ndarray:
        """Half-bead column u = 2 i + (j % 2) of each bead, shape=(n_beads,)."""
        i = np.tile(np.arange(self.n_per_ring), self.n_rings)
        return 2 * i + (self.ring % 2)

    def index(self, ring: np.ndarray, column: np.ndarray) -> np.ndarray:
        """Bead index at (ring, half-bead column); columns wrap around the cylinder.

        Parameters
        ----------
        ring : array_like of int
            Ring index j of each bead.
        column : array_like of int
            Half-bead column u = 2 i + (j % 2), taken modulo 2 N.

        Returns
        -------
        ndarray of int
            Bead index ``j*N + (u mod 2N) // 2``, broadcast shape of ``ring`` and ``column``.
        """
        return np.asarray(ring) * self.n_per_ring + (np.asarray(column) % (2 * self.n_per_ring)) // 2

    @cached_property
    def reference_angle(self) -> np.ndarray:
        """Azimuth of each bead in the built shell, radians, shape=(n_beads,)."""
        return np.pi * self.column / self.n_per_ring

    def positions(self) -> np.ndarray:
        """The undeformed shell: bead positions with the axis along z from z = 0.

        Returns
        -------
        ndarray, shape (n_beads, 3)
            Bead positions in sigma: (R0 cos phi, R0 sin phi, j h), with phi the reference angle.
        """
        phi = self.reference_angle
        return np.column_stack([self.R0 * np.cos(phi), self.R0 * np.sin(phi), self.ring * self.ring_spacing])

    @cached_property
    def bonds(self) -> np.ndarray:
        """Nearest-neighbour pairs, shape=(n_bonds, 2): N*M ring bonds, then 2*N*(M-1) between rings."""
        j, u = self.ring, self.column
        me = np.arange(self.n_beads)
        ring_bonds = np.column_stack([me, self.index(j, u + 2)])
        up = j < self.n_rings - 1
        right = np.column_stack([me[up], self.index(j[up] + 1, u[up] + 1)])
        left = np.column_stack([me[up], self.index(j[up] + 1, u[up] - 1)])
        return np.concatenate([ring_bonds, right, left])

    @cached_property
    def angle_family(self) -> np.ndarray:
        """Line family (RING, HELIX_PLUS, HELIX_MINUS) of each angle, shape=(n_angles,)."""
        n_in = self.n_per_ring * (self.n_rings - 2)
        return np.concatenate(
            [np.full(self.n_beads, RING), np.full(n_in, HELIX_PLUS), np.full(n_in, HELIX_MINUS)]
        )

    @cached_property
    def angles(self) -> np.ndarray:
        """Triples (previous, centre, next) along the lattice lines, shape=(n_angles, 3):
        N*M ring angles, then N*(M-2) on each helical family."""
        j, u = self.ring, self.column
        me = np.arange(self.n_beads)
        ring = np.column_stack([self.index(j, u - 2), me, self.index(j, u + 2)])
        inner = (j > 0) & (j < self.n_rings - 1)
        ji, ui, mi = j[inner], u[inner], me[inner]
        plus = np.column_stack([self.index(ji - 1, ui - 1), mi, self.index(ji + 1, ui + 1)])
        minus = np.column_stack([self.index(ji - 1, ui + 1), mi, self.index(ji + 1, ui - 1)])
        return np.concatenate([ring, plus, minus])

    def study_rest_angles(self) -> np.ndarray:
        """The study's literal rest angles: (2 pi R0 - 2 a0)/(2 pi R0) pi on rings, pi on helices.

        Returns
        -------
        ndarray, shape (n_angles,)
            Rest angle of each angle of ``angles``, in radians.
        """
        ring_theta = (2 * np.pi * self.R0 - 2 * self.a0) / (2 * np.pi * self.R0) * np.pi
        return np.where(self.angle_family == RING, ring_theta, np.pi)

    @cached_property
    def end_rings(self) -> tuple[np.ndarray, np.ndarray]:
        """Bead indices of the bottom (z = 0) and the top ring, each shape=(n_per_ring,)."""
        n = self.n_per_ring
        return np.arange(n), np.arange(self.n_beads - n, self.n_beads)
