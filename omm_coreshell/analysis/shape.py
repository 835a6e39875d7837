"""The shell in its own lattice coordinates.

The lattice topology is fixed, so every frame maps to regular arrays indexed
by (ring j, bead i): bead ``j*N + i`` sits at ``[..., j, i]``.  These stay
meaningful under large deformation and folding, where a map on the lab-frame
(angle, z) would not (two layers of a fold share the same (angle, z)).

For positions ``x`` (sigma) and an axis through ``center`` along z:

- ``r[j, i]   = sqrt((x - cx)^2 + (y - cy)^2)``                       radius, sigma
- ``dphi[j, i] = wrap(atan2(y - cy, x - cx) - phi_ref[j, i])``       azimuth relative
  to the bead's reference azimuth ``phi_ref = pi u / N`` (u the half-bead column),
  wrapped into (-pi, pi], radians
- ``z[j, i]``                                                        axial position, sigma

Material (Lagrangian) coordinates, the same in every frame:
``s[j] = j h`` (h = a0 sqrt(3)/2, the built axial position of ring j) and
``phi_ref[j, i]``.  Mode analysis (modes.py) works in these coordinates, so
wavenumbers are per unit *reference* length.

Shapes: a single frame ``positions`` of shape (n_beads, 3) gives arrays of
shape (M, N) (M = n_rings, N = n_per_ring); a stack of shape
(n_frames, n_beads, 3) gives (n_frames, M, N).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model.lattice import ShellLattice

__all__ = [
    "ShellShape",
    "lattice_coordinates",
    "grid",
    "material_axial",
    "reference_azimuth",
    "ring_means",
    "lattice_triangles",
]


def grid(values: np.ndarray, lattice: ShellLattice) -> np.ndarray:
    """Per-bead values, shape=(..., n_beads) -> shape=(..., M, N) by (ring, bead).

    Parameters
    ----------
    values : ndarray, shape (..., n_beads)
        One value per bead, in bead order.
    lattice : ShellLattice
        The shell's lattice.

    Returns
    -------
    ndarray, shape (..., M, N)
        The same values (a reshaped view where possible), ``[..., j, i]`` for bead ``j*N + i``.
    """
    values = np.asarray(values)
    return values.reshape(values.shape[:-1] + (lattice.n_rings, lattice.n_per_ring))


def reference_azimuth(lattice: ShellLattice) -> np.ndarray:
    """phi_ref[j, i] = pi u / N, the reference azimuth of each bead.

    Parameters
    ----------
    lattice : ShellLattice
        The shell's lattice.

    Returns
    -------
    ndarray, shape (M, N)
        phi_ref in radians.
    """
    return grid(lattice.reference_angle, lattice)


def material_axial(lattice: ShellLattice) -> np.ndarray:
    """s[j] = j h, the built axial position of each ring.

    Parameters
    ----------
    lattice : ShellLattice
        The shell's lattice.

    Returns
    -------
    ndarray, shape (M,)
        s in sigma.
    """
    return np.arange(lattice.n_rings) * lattice.ring_spacing


@dataclass(frozen=True)
class ShellShape:
    """One frame (or a stack) of the shell on its lattice.

    Parameters
    ----------
    r : ndarray, shape (M, N) or (n_frames, M, N)
        Radius from the axis, in sigma.
    dphi : ndarray, shape of r
        Azimuth relative to the bead's reference azimuth, in (-pi, pi], radians.
    z : ndarray, shape of r
        Axial position, in sigma.
    lattice : ShellLattice
        The lattice; its R0 is the built mid-surface radius.
    center : tuple
        The axis position (x, y) used, in sigma (with ``"centroid"`` on a stack: one (x, y) per frame).
    """

    r: np.ndarray
    dphi: np.ndarray
    z: np.ndarray
    lattice: ShellLattice
    center: tuple

    @property
    def w(self) -> np.ndarray:
        """Radial displacement r - R0, sigma, shape of r."""
        return self.r - self.lattice.R0

    @property
    def phi(self) -> np.ndarray:
        """Azimuth phi_ref + dphi (not wrapped to a period), radians, shape of r."""
        return reference_azimuth(self.lattice) + self.dphi


def lattice_coordinates(positions: np.ndarray, lattice: ShellLattice, center=(0.0, 0.0)) -> ShellShape:
    """Map positions to (ring, bead) arrays of radius, relative azimuth and z.

    Parameters
    ----------
    positions : ndarray, shape (n_beads, 3) or (n_frames, n_beads, 3)
        Bead positions in sigma.
    lattice : ShellLattice
        The shell's lattice.
    center : tuple of float or "centroid", default (0.0, 0.0)
        The axis (x, y) in sigma; ``"centroid"`` uses each frame's mean x, y
        (for shells without a core, whose axis may drift).

    Returns
    -------
    ShellShape
        Arrays of shape (M, N) or (n_frames, M, N).

    Raises
    ------
    ValueError
        If ``positions`` does not have n_beads rows of 3, or ``center`` is a string other than
        "centroid".
    """
    x = np.asarray(positions, dtype=float)
    if x.shape[-2:] != (lattice.n_beads, 3):
        raise ValueError(f"positions must have shape (..., {lattice.n_beads}, 3), got {x.shape}")
    if isinstance(center, str):
        if center != "centroid":
            raise ValueError(f"center must be (x, y) or 'centroid', got {center!r}")
        c = x[..., :2].mean(axis=-2, keepdims=True)
        center_out = tuple(np.squeeze(c[..., 0, :]).tolist())
    else:
        c = np.asarray(center, dtype=float)
        center_out = tuple(c.tolist())
    dx = x[..., 0] - c[..., 0]
    dy = x[..., 1] - c[..., 1]
    r = np.hypot(dx, dy)
    dphi = np.angle(np.exp(1j * (np.arctan2(dy, dx) - lattice.reference_angle)))
    return ShellShape(
        r=grid(r, lattice),
        dphi=grid(dphi, lattice),
        z=grid(x[..., 2], lattice),
        lattice=lattice,
        center=center_out,
    )


def ring_means(a: np.ndarray) -> np.ndarray:
    """Mean over the beads of each ring: shape=(..., M, N) -> (..., M).

    Parameters
    ----------
    a : ndarray, shape (..., M, N)
        Values on the lattice grid.

    Returns
    -------
    ndarray, shape (..., M)
        The mean over the last axis.
    """
    return np.asarray(a).mean(axis=-1)


def lattice_triangles(lattice: ShellLattice, wrap: bool = True) -> np.ndarray:
    """The lattice's triangles as bead-index triples, shape=(2 N (M-1), 3).

    For each bead (j, u) below the top ring: (j,u), (j,u+2), (j+1,u+1) and
    (j,u), (j+1,u+1), (j+1,u-1).  With ``wrap=False`` the triangles that cross
    the seam at azimuth 0 (for flat, unrolled maps) are left out.

    Parameters
    ----------
    lattice : ShellLattice
        The shell's lattice.
    wrap : bool, default True
        Keep the triangles that cross the seam.

    Returns
    -------
    ndarray of int, shape (n_triangles, 3)
        Bead-index triples; n_triangles = 2 N (M-1) with ``wrap``, fewer without.
    """
    j, u = lattice.ring, lattice.column
    keep = j < lattice.n_rings - 1
    j, u = j[keep], u[keep]
    me = lattice.index(j, u)
    t1 = np.column_stack([me, lattice.index(j, u + 2), lattice.index(j + 1, u + 1)])
    t2 = np.column_stack([me, lattice.index(j + 1, u + 1), lattice.index(j + 1, u - 1)])
    tri = np.concatenate([t1, t2])
    if not wrap:
        n2 = 2 * lattice.n_per_ring
        cols = np.concatenate([np.column_stack([u, u + 2, u + 1]), np.column_stack([u, u + 1, u - 1])])
        tri = tri[((cols >= 0) & (cols < n2)).all(axis=1)]
    return tri
