"""Small systems with known answers for the protocols' tests."""

import math

import numpy as np
import openmm


def _external(system, expression, group, particles, **parameters):
    """A CustomExternalForce of ``expression`` on ``particles`` in force group ``group``, its global
    parameters ``parameters`` (in order), added to ``system``."""
    force = openmm.CustomExternalForce(expression)
    for name, value in parameters.items():
        force.addGlobalParameter(name, value)
    for i in particles:
        force.addParticle(i, [])
    force.setForceGroup(group)
    system.addForce(force)


class Truss:
    """The von Mises truss: two bars (stiffness k, rest length l0 = sqrt(a^2 + h^2)) from supports at
    (+-a, 0, 0) to an apex at (0, 0, h), the apex loaded along z by a spring of stiffness ks from the
    control point u (the Context parameter ``wall_moving_z``).

    The bars push the apex up with R(y) = -2 k (l - l0) y / l, l = sqrt(a^2 + y^2); the apex is in
    equilibrium where R(y) = ks (y - u), so u(y) = y - R(y)/ks.  Lowering u, the apex follows its
    branch until du/dy = 0, i.e. R'(y) = ks, where R'(y) = -2k + 2k l0 a^2 / l^3: it snaps at
    l_s^3 = 2 k l0 a^2 / (2k + ks) (when R'(0) = 2k (l0 - a)/a > ks, else it never snaps).

    The supports are beads held by stiff isotropic springs (k_hold; force group 4, "wall_fixed"),
    each in series with its bar: the formulas use the series stiffness k k_hold / (k + k_hold) for k.
    The apex is held on the z axis by another (group 7); the bars are group 0, the loading spring
    group 5 ("wall_moving").
    """

    groups = {"stretch": 0, "wall_fixed": 4, "wall_moving": 5, "guide": 7}

    def __init__(self, a=1.0, h=0.5, k=100.0, ks=10.0, k_hold=1e5):
        self.a, self.h, self.ks = a, h, ks
        self.k = k * k_hold / (k + k_hold)  # the bar in series with its support's spring
        self.l0 = math.hypot(a, h)
        s = openmm.System()
        for _ in range(3):
            s.addParticle(1.0)
        bars = openmm.HarmonicBondForce()
        bars.addBond(0, 2, self.l0, k)
        bars.addBond(1, 2, self.l0, k)
        bars.setForceGroup(0)
        s.addForce(bars)
        hold = openmm.CustomExternalForce("0.5*k_hold*((x - x0)^2 + (y - y0)^2 + (z - z0)^2)")
        hold.addGlobalParameter("k_hold", k_hold)
        for name in ("x0", "y0", "z0"):
            hold.addPerParticleParameter(name)
        hold.addParticle(0, [-a, 0.0, 0.0])
        hold.addParticle(1, [a, 0.0, 0.0])
        hold.setForceGroup(4)
        s.addForce(hold)
        _external(s, "0.5*ks*(z - wall_moving_z)^2", 5, [2], ks=ks, wall_moving_z=h)
        _external(s, "0.5*k_hold*(x^2 + y^2)", 7, [2], k_hold=k_hold)
        self.system = s
        self.positions = np.array([[-a, 0, 0], [a, 0, 0], [0, 0, h]], dtype=float)

    def context(self, temperature=0.0, seed=1):
        integrator = openmm.LangevinMiddleIntegrator(temperature / 0.00831446261815324, 1.0, 0.001)
        integrator.setRandomNumberSeed(seed)
        ctx = openmm.Context(self.system, integrator, openmm.Platform.getPlatformByName("Reference"))
        ctx.setPositions(self.positions)
        return ctx

    def R(self, y):
        bar = math.hypot(self.a, y)
        return -2 * self.k * (bar - self.l0) * y / bar

    def u(self, y):
        return y - self.R(y) / self.ks

    def energy(self, y, u):
        bar = math.hypot(self.a, y)
        return self.k * (bar - self.l0) ** 2 + 0.5 * self.ks * (y - u) ** 2

    def snap(self):
        """(y_s, u_s, P_s): the apex height, control point and load at the snap."""
        l_s = (2 * self.k * self.l0 * self.a**2 / (2 * self.k + self.ks)) ** (1 / 3)
        y_s = math.sqrt(l_s**2 - self.a**2)
        return y_s, self.u(y_s), self.R(y_s)

    def near_branch(self, u):
        """The apex height on the loaded branch (y_s < y <= h) at control point u >= u_s (bisection)."""
        lo, hi = self.snap()[0], self.h
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if self.u(mid) < u else (lo, mid)
        return 0.5 * (lo + hi)

    def far_branch(self, u):
        """The apex height on the snapped-through branch (y < 0) at control point u (bisection)."""
        lo, hi = -3 * self.h - 10, -self.snap()[0]
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if self.u(mid) < u else (lo, mid)
        return 0.5 * (lo + hi)


class Strut:
    """A two-bar Euler strut: beads 0, 1, 2 on the z axis joined by bars (stiffness k_bar, rest length
    l0), bead 1's bending held by k_b |x_0 - 2 x_1 + x_2|^2 / 2 over the x and y components (a discrete
    beam's curvature), bead 0 held at the origin and bead 2 on the axis by stiff springs (k_hold), and
    bead 2 loaded along z by a spring of stiffness k_w from the control point u (``wall_moving_z``).

    Straight, under a load P, each bar is l = l0 - P / k_bar long and bead 1's sideways stiffness is
    4 k_b (the bending) - 2 P / l (each compressed bar's geometric stiffness, -P / l): the straight
    strut is stable below P_c = 2 k_b l, i.e. P_c = 2 k_b l0 / (1 + 2 k_b / k_bar), and a saddle
    above it (up to O(k_b / k_hold)).  The straight state has no force across the axis, so a
    minimiser started on the axis stays there past P_c.
    """

    groups = {"stretch": 0, "bend": 1, "wall_fixed": 4, "wall_moving": 5, "guide": 7}

    def __init__(self, l0=1.0, k_bar=1e3, k_b=1.0, k_w=100.0, k_hold=1e5):
        self.l0, self.k_bar, self.k_b, self.k_w = l0, k_bar, k_b, k_w
        s = openmm.System()
        for _ in range(3):
            s.addParticle(1.0)
        bars = openmm.HarmonicBondForce()
        bars.addBond(0, 1, l0, k_bar)
        bars.addBond(1, 2, l0, k_bar)
        bars.setForceGroup(0)
        s.addForce(bars)
        bend = openmm.CustomCompoundBondForce(3, "0.5*k_b*((x1 - 2*x2 + x3)^2 + (y1 - 2*y2 + y3)^2)")
        bend.addGlobalParameter("k_b", k_b)
        bend.addBond([0, 1, 2], [])
        bend.setForceGroup(1)
        s.addForce(bend)
        _external(s, "0.5*k_hold*(x^2 + y^2 + z^2)", 4, [0], k_hold=k_hold)
        _external(s, "0.5*k_w*(z - wall_moving_z)^2", 5, [2], k_w=k_w, wall_moving_z=2 * l0)
        _external(s, "0.5*k_hold*(x^2 + y^2)", 7, [2], k_hold=k_hold)
        self.system = s
        self.positions = np.array([[0, 0, 0], [0, 0, l0], [0, 0, 2 * l0]], dtype=float)

    def context(self):
        integrator = openmm.VerletIntegrator(0.001)
        ctx = openmm.Context(self.system, integrator, openmm.Platform.getPlatformByName("Reference"))
        ctx.setPositions(self.positions)
        return ctx

    def critical_load(self):
        """P_c, the load above which the straight strut is unstable."""
        return 2 * self.k_b * self.l0 / (1 + 2 * self.k_b / self.k_bar)

    def sideways_stiffness(self, P):
        """The straight strut's lowest Hessian eigenvalue under the load P (a degenerate pair)."""
        return 4 * self.k_b - 2 * P / (self.l0 - P / self.k_bar)


class Column:
    """A column of n beads on the z axis between two walls: harmonic bonds (stiffness k, rest length b)
    between neighbours, bead 0 pushed by a WCA wall at z = 0 (the shells' wall, force group 4) and bead
    n - 1 by one at z = ``wall_moving_z`` (group 5), the beads held on the axis (group 7).

    In equilibrium every bond and both walls carry one compressive load P: the walls' gaps g are where
    the WCA force 24 (2 g^-13 - g^-7) is P, the bonds are b - P/k long, so that the walls are
    D(P) = 2 g(P) + (n - 1)(b - P/k) apart (:meth:`load` inverts it).
    """

    groups = {"stretch": 0, "wall_fixed": 4, "wall_moving": 5, "guide": 7}
    wall_range = 2.0 ** (1.0 / 6.0)

    def __init__(self, n=6, b=1.0, k=1e3, k_hold=1e5):
        from omm_coreshell.model.forces import wca_expression

        self.n, self.b, self.k = n, b, k
        s = openmm.System()
        for _ in range(n):
            s.addParticle(1.0)
        bonds = openmm.HarmonicBondForce()
        for i in range(n - 1):
            bonds.addBond(i, i + 1, b, k)
        s.addForce(bonds)
        self.D0 = 2 * self.wall_range + (n - 1) * b  # the walls just touching, no load
        _external(s, wca_expression("z - wall_fixed_z", "1", "1"), 4, [0], wall_fixed_z=0.0)
        _external(s, wca_expression("wall_moving_z - z", "1", "1"), 5, [n - 1], wall_moving_z=self.D0)
        _external(s, "0.5*k_hold*(x^2 + y^2)", 7, range(n), k_hold=k_hold)
        self.system = s
        self.positions = np.array([[0, 0, self.wall_range + i * b] for i in range(n)], dtype=float)

    def context(self):
        integrator = openmm.VerletIntegrator(0.001)
        ctx = openmm.Context(self.system, integrator, openmm.Platform.getPlatformByName("Reference"))
        ctx.setPositions(self.positions)
        return ctx

    @staticmethod
    def gap(P):
        """The wall gap g at which the WCA force 24 (2 g^-13 - g^-7) is P > 0 (bisection)."""
        lo, hi = 0.1, 2.0 ** (1.0 / 6.0)
        for _ in range(200):
            g = 0.5 * (lo + hi)
            lo, hi = (g, hi) if 24 * (2 * g**-13 - g**-7) > P else (lo, g)
        return 0.5 * (lo + hi)

    def load(self, D):
        """The load P at which the walls are D apart (D below D0), by bisection on D(P)."""
        lo, hi = 0.0, 1e7
        for _ in range(200):
            P = 0.5 * (lo + hi)
            lo, hi = (P, hi) if 2 * self.gap(P) + (self.n - 1) * (self.b - P / self.k) > D else (lo, P)
        return 0.5 * (lo + hi)
