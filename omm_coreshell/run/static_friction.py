"""Coulomb friction in a relaxation: the quasistatic protocol's friction (core.friction, walls.friction).

In dynamics the ShellIntegrator applies Coulomb friction to the velocities (docs/model.md,
"Friction").  A quasistatic increment has no velocities: the shell goes from one equilibrium to the
next by a minimiser.  Coulomb friction is rate-independent, so it has a quasi-static limit of its own,
the incremental one of contact mechanics: over an increment, with the normal forces N_i of the state
it starts from (explicit in N), the new state minimises

    E(x) + sum_i mu N_i |d_i(x)|,      d_i = the tangential part of x_i - a_i,

a_i the bead's position at the start of the increment (its anchor), the tangent that of the contact
there: of the core's surface (the radial part removed) or of an end wall (the z part removed).  The
minimum is Coulomb's law: a bead sticks (d_i = 0) while the other forces' tangential part is at most
mu N_i, and slips against a force of exactly mu N_i opposite its slip when they would exceed it; the
friction term at the minimum is the work dissipated by friction over the increment.

``|d|`` is not differentiable at 0, where a stuck bead sits, so the term is smoothed over a slip
length ``SLIP`` (a Huber function: mu N |d|^2 / (2 SLIP) below SLIP, mu N (|d| - SLIP / 2) above):
a stuck bead may move by up to SLIP under the largest force that holds it, a tangential stiffness
mu N / SLIP, as a granular contact model's tangential spring.  Its anchor is reset to its position
after every increment, so a bead held at the friction limit creeps by at most SLIP per increment
(1e-5 sigma: 1e-3 sigma over a hundred increments).

:class:`StaticFriction` (the coefficients and the force groups) gives an :class:`Increment` for the
state a Context is in (its anchors and normal forces); the increment's :meth:`Increment.term` is the
``extra`` term of :func:`omm_coreshell.run.relax.relax`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import openmm

__all__ = ["SLIP", "StaticFriction", "Increment"]

#: The Huber smoothing length of |d| (sigma): the most a stuck bead moves under its largest load.
SLIP = 1e-5


@dataclass(frozen=True)
class StaticFriction:
    """Coulomb friction coefficients and where their normal forces come from.

    Parameters
    ----------
    core : float
        Coefficient between the shell and the core (core.friction).
    wall : float
        Coefficient between the shell and each end wall (walls.friction).
    groups : dict
        Force groups by name (BuiltSystem.groups): "core", "wall_fixed", "wall_moving" where present.
    slip : float, default SLIP
        The smoothing length, sigma.
    """

    core: float
    wall: float
    groups: dict
    slip: float = SLIP

    @classmethod
    def for_scene(cls, built) -> "StaticFriction | None":
        """The friction of a built scene, or None where it has none."""
        s = built.scene
        if not s.has_friction:
            return None
        return cls(s.core_friction, s.wall_friction, dict(built.groups))

    def _group_forces(self, context: openmm.Context, name: str) -> np.ndarray | None:
        if name not in self.groups:
            return None
        state = context.getState(getForces=True, groups={self.groups[name]})
        return state.getForces(asNumpy=True)._value.astype(float)

    def start(self, context: openmm.Context) -> "Increment":
        """The increment starting from the Context's state: its positions as anchors, the normal force
        of each bead on the core (the core force's outward radial part) and on the walls (|F_z|)."""
        x = context.getState(getPositions=True).getPositions(asNumpy=True)._value.astype(float)
        n = x.shape[0]
        radial = np.zeros((n, 3))
        rho = np.hypot(x[:, 0], x[:, 1])
        ok = rho > 0
        radial[ok, 0] = x[ok, 0] / rho[ok]
        radial[ok, 1] = x[ok, 1] / rho[ok]
        core_n = np.zeros(n)
        if self.core > 0:
            f = self._group_forces(context, "core")
            if f is not None:
                core_n = np.maximum((f * radial).sum(axis=1), 0.0)
        wall_n = np.zeros(n)
        if self.wall > 0:
            for name in ("wall_fixed", "wall_moving"):
                f = self._group_forces(context, name)
                if f is not None:
                    wall_n += np.abs(f[:, 2])
        return Increment(x, radial, self.core * core_n, self.wall * wall_n, self.slip)


@dataclass
class Increment:
    """The friction of one increment: anchors, contact normals and the friction limits mu N per bead.

    Attributes
    ----------
    anchors : ndarray, shape (n, 3)
        Positions at the increment's start, sigma.
    radial : ndarray, shape (n, 3)
        The core's outward normal at each anchor.
    core_limit, wall_limit : ndarray, shape (n,)
        mu N of each bead on the core and on the walls, epsilon/sigma.
    slip : float
        The smoothing length, sigma.
    """

    anchors: np.ndarray
    radial: np.ndarray
    core_limit: np.ndarray
    wall_limit: np.ndarray
    slip: float

    def _parts(self, x: np.ndarray):
        d = x - self.anchors
        core_d = d - (d * self.radial).sum(axis=1, keepdims=True) * self.radial
        wall_d = d.copy()
        wall_d[:, 2] = 0.0
        return core_d, wall_d

    def _huber(self, limit: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        r = np.sqrt((d * d).sum(axis=1))
        e = np.where(r < self.slip, 0.5 * r * r / self.slip, r - 0.5 * self.slip) * limit
        f = -(limit / np.maximum(r, self.slip))[:, None] * d
        return e, f

    def term(self, x: np.ndarray) -> tuple[float, np.ndarray]:
        """The friction term at positions ``x``: its energy (epsilon) and forces (epsilon/sigma)."""
        core_d, wall_d = self._parts(x)
        ec, fc = self._huber(self.core_limit, core_d)
        ew, fw = self._huber(self.wall_limit, wall_d)
        return float(ec.sum() + ew.sum()), fc + fw

    def work(self, x: np.ndarray) -> float:
        """The work dissipated by friction from the anchors to ``x``: the term's value there."""
        return self.term(x)[0]

    def core_axial(self, x: np.ndarray) -> float:
        """The z component of the core's friction force on the shell at ``x``, summed (epsilon/sigma)."""
        core_d, _ = self._parts(x)
        return float(self._huber(self.core_limit, core_d)[1][:, 2].sum())
