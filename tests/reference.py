"""An independent numpy implementation of the model's energies (docs/model.md), for tests.

Written from the formulas, not from the package's expressions: angles by
arccos of the normalised dot product, walls and core by their distances.
"""

import numpy as np

WCA = 2.0 ** (1.0 / 6.0)


def wca(d, eps, sigma):
    d = np.asarray(d, dtype=float)
    out = np.zeros_like(d)
    m = d < WCA * sigma
    sr6 = (sigma / d[m]) ** 6
    out[m] = 4 * eps * (sr6**2 - sr6) + eps
    return out


def stretch_energy(x, bonds, r0, ks):
    r = np.linalg.norm(x[bonds[:, 1]] - x[bonds[:, 0]], axis=1)
    return 0.5 * ks * (r - r0) ** 2


def angle(x, triples):
    u = x[triples[:, 0]] - x[triples[:, 1]]
    w = x[triples[:, 2]] - x[triples[:, 1]]
    c = np.sum(u * w, axis=1) / (np.linalg.norm(u, axis=1) * np.linalg.norm(w, axis=1))
    return np.arccos(np.clip(c, -1, 1))


def bend_energy(x, triples, theta0, kb, plasticity="none", yield_rad=np.deg2rad(10)):
    d = np.abs(angle(x, triples) - theta0)
    e = 0.5 * kb * d**2
    if plasticity == "softening":
        beyond = d > yield_rad
        u = d[beyond] - yield_rad
        e[beyond] = kb * yield_rad**2 / 2 + kb * yield_rad * u + (kb / 2) * u**2 / 2
    elif plasticity == "torque_halved":
        # the integral of the torque kb d (|d| <= d_y), (kb/2) d beyond: kb d_y^2/2 + (kb/4)(d^2 - d_y^2)
        beyond = d > yield_rad
        e[beyond] = kb * yield_rad**2 / 2 + (kb / 4) * (d[beyond] ** 2 - yield_rad**2)
    return e


def wca_pair_energy(x, bonds, eps, sigma):
    n = len(x)
    excluded = set(map(tuple, np.sort(bonds, axis=1).tolist()))
    diff = x[:, None, :] - x[None, :, :]
    r = np.sqrt((diff**2).sum(-1))
    iu, ju = np.triu_indices(n, 1)
    close = r[iu, ju] < WCA * sigma
    total = 0.0
    for i, j in zip(iu[close], ju[close]):
        if (i, j) not in excluded:
            total += wca(np.array([r[i, j]]), eps, sigma)[0]
    return total


def core_energy(x, R_in, eps, sigma):
    return wca(np.hypot(x[:, 0], x[:, 1]) - R_in, eps, sigma)


def wall_energy(x, z_fixed, z_moving, eps, sigma):
    return wca(x[:, 2] - z_fixed, eps, sigma), wca(z_moving - x[:, 2], eps, sigma)
