"""Energies per bead and per region, from positions, in numpy.

The same formulas as the forces of build.py (reduced units, theta in radians):

- stretch, per bond: ``ks (r - r0)^2 / 2``, split half to each of its two beads;
- bend, per triple along a lattice line, ``d = theta - theta0``: ``kb d^2/2``, or
  with softening ``kb (d^2/2 - max(0, |d| - d_y)^2 / 4)``, or with permanent_set
  ``kb (d^2/2 - max(0, |d| - d_y)^2 / 2)``; given to the middle bead.  With
  permanent_set theta0 moves during a run: pass the current rest angles;
- wca, per non-bonded pair closer than 2^(1/6) sigma_w:
  ``eps (4 s6 (s6 - 1) + 1)``, ``s6 = (sigma_w / r)^6``, split half to each bead;
- core, per bead, the same WCA form on ``d = sqrt(x^2 + y^2) - R_in``;
- wall_fixed, wall_moving, per bead, the same form on ``z - z_fixed`` and ``z_moving - z``;
- clamp, per end-ring bead: ``clamp_k ((x - x0)^2 + (y - y0)^2) / 2``.

So ``bead_energies(x, built)[term].sum()`` is the energy of that term's force
group.  The moving wall's position changes during a run: pass it (run/wall_track.py says
where it was at a frame).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from ..model.lattice import angles_of, distances_of
from ..model.scene import WCA_RANGE

__all__ = [
    "bead_energies",
    "region_energies",
    "bend_energy_of",
]


def _wca(d: np.ndarray, eps: float, sigma: float) -> np.ndarray:
    out = np.zeros_like(d, dtype=float)
    m = d < WCA_RANGE * sigma
    s6 = (sigma / d[m]) ** 6
    out[m] = eps * (4 * s6 * (s6 - 1) + 1)
    return out


def bend_energy_of(
    theta: np.ndarray,
    theta0: np.ndarray,
    kb: float,
    plasticity: str = "none",
    yield_rad: float = np.deg2rad(10.0),
) -> np.ndarray:
    """Bending energy of each angle (epsilon), shape of theta.

    With ``d = theta - theta0``: ``kb d^2/2``; softening ``kb (d^2/2 - max(0, |d| - d_y)^2 / 4)``;
    permanent_set ``kb (d^2/2 - max(0, |d| - d_y)^2 / 2)``; torque_halved ``kb (d^2 + d_y^2)/4`` beyond
    the yield angle.  Any other ``plasticity`` gives the harmonic form.

    Parameters
    ----------
    theta : ndarray
        Angles, in radians.
    theta0 : ndarray
        Rest angles, in radians, broadcastable to ``theta``.
    kb : float
        Bending stiffness, in epsilon/rad^2.
    plasticity : str, default "none"
        "none", "softening", "permanent_set" or "torque_halved".
    yield_rad : float, default 10 degrees
        Yield angle d_y, in radians.

    Returns
    -------
    ndarray
        Energy of each angle, in epsilon, shape of ``theta``.
    """
    d = theta - theta0
    e = 0.5 * d**2
    if plasticity == "softening":
        e = e - 0.25 * np.maximum(0.0, np.abs(d) - yield_rad) ** 2
    elif plasticity == "permanent_set":
        e = e - 0.5 * np.maximum(0.0, np.abs(d) - yield_rad) ** 2
    elif plasticity == "torque_halved":
        e = np.where(np.abs(d) > yield_rad, 0.25 * (d**2 + yield_rad**2), e)
    return kb * e


def bead_energies(
    positions: np.ndarray, built, wall_moving_z: float | None = None, rest_angles: np.ndarray | None = None
) -> dict:
    """Energy of each term given to beads.

    Parameters
    ----------
    positions : ndarray, shape (n_beads, 3)
        Bead positions in sigma.
    built : BuiltSystem
        The system (lattice, scene, rest lengths, rest angles, wall positions).
    wall_moving_z : float, optional
        The moving wall's z, in sigma (default: where it was built).
    rest_angles : ndarray, shape (n_angles,), optional
        theta0 of every angle, in radians (default: built.rest_angles).

    Returns
    -------
    dict
        Term name -> shape=(n_beads,) array in epsilon, for the terms in ``built.groups`` (stretch, bend,
        wca, core, wall_fixed, wall_moving, clamp): stretch and bend always, wca when ``built.groups``
        has it, core with a core, the walls with walls, clamp with clamped ends.
    """
    x = np.asarray(positions, dtype=float)
    lat, sc = built.lattice, built.scene
    s = sc.shell
    n = lat.n_beads
    out = {}

    bonds = lat.bonds
    eb = 0.5 * s.ks * (distances_of(x, bonds) - built.rest_lengths) ** 2
    out["stretch"] = 0.5 * (np.bincount(bonds[:, 0], eb, n) + np.bincount(bonds[:, 1], eb, n))

    tri = lat.angles
    theta0 = built.rest_angles if rest_angles is None else rest_angles
    ea = bend_energy_of(
        angles_of(x, tri), theta0, s.bending_stiffness, s.plasticity, np.deg2rad(s.yield_angle)
    )
    out["bend"] = np.bincount(tri[:, 1], ea, n)

    if "wca" in built.groups:
        cut = WCA_RANGE * s.wca_sigma
        pairs = cKDTree(x).query_pairs(cut, output_type="ndarray")
        if len(pairs):

            def key(p):
                return np.minimum(p[:, 0], p[:, 1]) * n + np.maximum(p[:, 0], p[:, 1])

            pairs = pairs[~np.isin(key(pairs), key(bonds))]
        e = _wca(distances_of(x, pairs), s.wca_epsilon, s.wca_sigma) if len(pairs) else np.zeros(0)
        out["wca"] = (
            0.5 * (np.bincount(pairs[:, 0], e, n) + np.bincount(pairs[:, 1], e, n))
            if len(pairs)
            else np.zeros(n)
        )

    if sc.core is not None:
        out["core"] = _wca(np.hypot(x[:, 0], x[:, 1]) - sc.core.R_in, sc.core.epsilon, sc.core.sigma)

    if sc.walls is not None:
        w = sc.walls
        zm = built.wall_z0[1] if wall_moving_z is None else wall_moving_z
        out["wall_fixed"] = _wca(x[:, 2] - built.wall_z0[0], w.epsilon, w.sigma)
        out["wall_moving"] = _wca(zm - x[:, 2], w.epsilon, w.sigma)
        if w.ends == "clamped":
            e = np.zeros(n)
            ends = np.concatenate(lat.end_rings)
            x0 = built.positions[ends]
            e[ends] = 0.5 * w.clamp_k * ((x[ends, 0] - x0[:, 0]) ** 2 + (x[ends, 1] - x0[:, 1]) ** 2)
            out["clamp"] = e
    return out


def region_energies(energies: dict, mask: np.ndarray) -> dict:
    """Sum each term over the beads in ``mask``; adds "Eb_Es" = bend/stretch.

    Parameters
    ----------
    energies : dict
        Term name -> shape=(n_beads,) array in epsilon (:func:`bead_energies`).
    mask : ndarray of bool, shape (n_beads,)
        The beads of the region.

    Returns
    -------
    dict
        Term name -> float sum in epsilon, and "Eb_Es" = bend/stretch (NaN where the stretching energy is
        zero).
    """
    out = {k: float(v[mask].sum()) for k, v in energies.items()}
    es = out.get("stretch", 0.0)
    out["Eb_Es"] = out.get("bend", 0.0) / es if es > 0 else float("nan")
    return out
