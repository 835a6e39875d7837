"""What a report reads from a Context, and the blow-up check.

- :func:`sample` reads every energy component (one ``getState`` per force group: each
  evaluates that group only) and the walls' forces into a :class:`Sample`, once per report,
  never every step.
- :data:`COLUMNS` is the single list of report.csv's columns: (name, unit, getter).
- :class:`BlowupCheck` checks each report for a blow-up, from the first on, against the absolute
  bounds of :class:`BlowupBounds` (derived from the model; docs/reliability.md), and raises
  :class:`SimulationBlowup` naming the term.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import openmm

from ..model.forces import BuiltSystem

__all__ = [
    "Sample",
    "sample",
    "COLUMNS",
    "SimulationBlowup",
    "BlowupBounds",
    "BlowupCheck",
    "contact_limit",
    "ENERGY_TERMS",
]

#: report.csv energy column -> force group name(s) it sums.
ENERGY_TERMS = {
    "E_stretch": ("stretch",),
    "E_bend": ("bend",),
    "E_wca": ("wca",),
    "E_core": ("core",),
    "E_wall": ("wall_fixed", "wall_moving"),
    "E_clamp": ("clamp",),
}


class SimulationBlowup(RuntimeError):
    """The integration blew up: a state broke a bound of :class:`BlowupBounds`, or OpenMM failed.

    Parameters
    ----------
    step : int
        The step of the report that found it.
    time : float
        Its time, in tau.
    term : str
        What the failure is blamed on: a force group (stretch, bend, wca, core, wall_fixed,
        wall_moving, clamp), "temperature" (a thermostat above the bound) or "the integrator"
        (OpenMM's own error).
    cause : str
        The likely cause and what to change.
    """

    def __init__(self, step: int, time: float, term: str, cause: str):
        self.step, self.time, self.term, self.cause = step, time, term, cause
        super().__init__(f"the simulation blew up at step {step} (t = {time:.6g} tau) in {term}: {cause}")


@dataclass
class Sample:
    """What one report reads from a Context.

    Parameters
    ----------
    step : int
        The step.
    time : float
        The time, in tau.
    energies : dict
        Force group name -> energy (epsilon).
    wall_fz : dict
        Wall group name -> sum of the z forces that group puts on the beads (epsilon/sigma).
    kinetic : float
        Kinetic energy, in epsilon.
    positions : ndarray, shape (n_beads, 3)
        Bead positions in sigma.
    velocities : ndarray, shape (n_beads, 3), optional
        Bead velocities in sigma/tau, when the state has them.
    """

    step: int
    time: float
    energies: dict
    wall_fz: dict
    kinetic: float
    positions: np.ndarray
    velocities: np.ndarray | None = None


def sample(
    context: openmm.Context, built: BuiltSystem, state: openmm.State, step: int, velocities: bool = False
) -> Sample:
    """Read every energy component (one getState per group) and the walls' forces.

    Parameters
    ----------
    context : openmm.Context
        The live context.
    built : BuiltSystem
        The system; its ``groups`` say which groups to read.
    state : openmm.State
        Must hold positions and energy (and velocities, if asked for).
    step : int
        The step of ``state``.
    velocities : bool, default False
        Keep the velocities too.

    Returns
    -------
    Sample
        What the report reads.
    """
    energies, wall_fz = {}, {}
    for name, group in built.groups.items():
        want_forces = name.startswith("wall_")
        st = context.getState(getEnergy=True, getForces=want_forces, groups={group})
        energies[name] = st.getPotentialEnergy()._value
        if want_forces:
            wall_fz[name] = float(st.getForces(asNumpy=True)._value[:, 2].sum())
    return Sample(
        step=step,
        time=state.getTime()._value,
        energies=energies,
        wall_fz=wall_fz,
        kinetic=state.getKineticEnergy()._value,
        positions=state.getPositions(asNumpy=True)._value,
        velocities=state.getVelocities(asNumpy=True)._value if velocities else None,
    )


def _wall_L(s: Sample, b: BuiltSystem) -> float:
    if b.scene.walls is None:
        return math.nan
    return b.scene.shell.length + b.scene.walls.v * s.time


def _shell_length(s: Sample, b: BuiltSystem) -> float:
    lo, hi = b.lattice.end_rings
    return float(s.positions[hi, 2].mean() - s.positions[lo, 2].mean())


def _energy(*groups):
    return lambda s, b: sum(s.energies.get(g, 0.0) for g in groups)


def _potential(s: Sample, b: BuiltSystem) -> float:
    return sum(s.energies.values())


#: The columns of report.csv: (name, unit, getter(sample, built)).  Reduced units.
COLUMNS = [
    ("step", "", lambda s, b: s.step),
    ("time", "tau", lambda s, b: s.time),
    ("L", "sigma", _wall_L),
    ("L_over_L0", "", lambda s, b: _wall_L(s, b) / b.scene.shell.length),
    ("L_shell", "sigma", _shell_length),
    *[(name, "epsilon", _energy(*groups)) for name, groups in ENERGY_TERMS.items()],
    ("E_potential", "epsilon", _potential),
    ("E_kinetic", "epsilon", lambda s, b: s.kinetic),
    ("E_total", "epsilon", lambda s, b: _potential(s, b) + s.kinetic),
    ("F_wall", "epsilon/sigma", lambda s, b: -s.wall_fz.get("wall_moving", 0.0)),
    ("F_wall_fixed", "epsilon/sigma", lambda s, b: s.wall_fz.get("wall_fixed", 0.0)),
    ("temperature", "epsilon/kB", lambda s, b: 2.0 * s.kinetic / (3 * b.lattice.n_beads)),
]


# ----------------------------------------------------------------------------------------------
# Blow-up detection from the physics (docs/reliability.md, "Blow-up detection", has the derivation)

#: WCA energy eps u(x) and curvature (eps/sigma^2) c(x) at x = r/sigma, for x below 2^(1/6).
_WCA_CUT = 2.0 ** (1.0 / 6.0)


def _wca_u(x: float) -> float:
    return 4.0 * (x**-12 - x**-6) + 1.0


def _wca_c(x: float) -> float:
    return 4.0 * (156.0 * x**-14 - 42.0 * x**-8)


def contact_limit(eps: float, sigma: float, mu: float, dt: float) -> tuple[float, float]:
    """The deepest WCA contact velocity Verlet integrates stably, and its energy.

    A contact of reduced mass ``mu`` whose curvature is U''(r) oscillates at omega = sqrt(U''/mu);
    the integrator is stable while omega dt < 2, i.e. down to the distance r* where
    U''(r*) = 4 mu / dt^2 (U'' falls monotonically with r below the cutoff 2^(1/6) sigma).

    Parameters
    ----------
    eps, sigma : float
        The contact's energy (epsilon) and length (sigma) scales.
    mu : float
        Reduced mass of the pair: m/2 between two beads, m against the core or a wall.
    dt : float
        The time step, in tau.

    Returns
    -------
    r_star : float
        The distance (from the bead or the surface), in sigma; the cutoff if even the shallowest
        contact is unstable at this dt.
    energy : float
        U(r*), in epsilon (0 at the cutoff).
    """
    limit = 4.0 * mu / dt**2
    if eps * _wca_c(_WCA_CUT) / sigma**2 >= limit:
        return _WCA_CUT * sigma, 0.0
    lo, hi = 1e-3, _WCA_CUT  # eps c(lo) / sigma^2 > limit >= eps c(hi) / sigma^2
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        if eps * _wca_c(mid) / sigma**2 > limit:
            lo = mid
        else:
            hi = mid
    return hi * sigma, eps * _wca_u(hi)


@dataclass(frozen=True)
class BlowupBounds:
    """The absolute bounds of a healthy run of a built scene, derived from its model.

    With m the bead mass, a0 the bond length, ks and kb the stiffnesses, dt the time step and T the
    thermostat's temperature (docs/reliability.md derives each):

    - ``T_max = ks a0^2 / 16``: the kinetic temperature at which the bonds' thermal fluctuation,
      about sqrt(T / ks), reaches a quarter of their length (the lattice no longer holds its shape),
      and also the temperature all the stretching energy ``e_max["stretch"]`` would make as heat;
    - ``v_max``: the fastest a bead may move and still have every contact it can meet integrated
      stably: ``sqrt(U(r*) / m)`` between beads (two beads head-on), ``sqrt(2 U(r*) / m)`` against
      the core and ``sqrt(2 U(r*) / m) - |v_wall|`` against the walls (:func:`contact_limit`), and
      ``a0 / (4 dt)`` (a quarter bond per step) in all; ``d_max = v_max dt`` is the largest
      displacement per step;
    - ``e_max``: energy per bead of each force group: ``3 ks a0^2 / 32`` for stretch (every bond a
      quarter off its length), ``U(r*)`` of its contact for wca, core and each wall (every bead in a
      contact as deep as the integrator can follow), ``clamp_k (a0/4)^2 / 2`` for clamp; bend has
      none (``kb (theta - theta0)^2 / 2`` with theta in [0, pi] is bounded by the geometry);
    - ``omega``: the lattice's fastest vibrations, ``sqrt(6 ks / m)`` (stretch: the top of the
      triangular lattice's band) and ``4 sqrt(kb / m) / a0`` (bend: the zigzag of a line); velocity
      Verlet needs ``dt sqrt(omega_s^2 + omega_b^2) < 2``.

    Parameters
    ----------
    T_max : float
        Largest kinetic temperature, epsilon/kB.
    v_max : float
        Largest bead speed, sigma/tau.
    d_max : float
        Largest displacement per step, sigma.
    e_max : dict
        Force group -> largest energy per bead, epsilon.
    omega : dict
        "stretch", "bend" -> angular frequency of the fastest vibration, 1/tau.
    speed_limits : dict
        What sets v_max: contact ("wca", "core", "wall", "lattice") -> its speed limit.
    """

    T_max: float
    v_max: float
    d_max: float
    e_max: dict
    omega: dict
    speed_limits: dict

    @classmethod
    def for_built(cls, built: BuiltSystem) -> "BlowupBounds":
        """The bounds of a built scene (its groups say which contacts it has).

        Parameters
        ----------
        built : BuiltSystem
            The system.

        Returns
        -------
        BlowupBounds
            The bounds.
        """
        sc = built.scene
        sh, d = sc.shell, sc.dynamics
        m, dt, a0 = d.mass, d.dt, sh.a0
        groups = built.groups
        e_max = {"stretch": 3.0 * sh.ks * a0**2 / 32.0}
        speeds = {"lattice": a0 / (4.0 * dt)}
        if "wca" in groups:
            _, u = contact_limit(sh.wca_epsilon, sh.wca_sigma, 0.5 * m, dt)
            e_max["wca"], speeds["wca"] = u, math.sqrt(u / m)
        if "core" in groups:
            _, u = contact_limit(sc.core.epsilon, sc.core.sigma, m, dt)
            e_max["core"], speeds["core"] = u, math.sqrt(2.0 * u / m)
        walls = [g for g in ("wall_fixed", "wall_moving") if g in groups]
        if walls:
            _, u = contact_limit(sc.walls.epsilon, sc.walls.sigma, m, dt)
            v_wall = abs(sc.walls.v) if "wall_moving" in groups else 0.0
            speeds["wall"] = max(math.sqrt(2.0 * u / m) - v_wall, 0.0)
            for g in walls:
                e_max[g] = u
        if "clamp" in groups:
            e_max["clamp"] = 0.5 * sc.walls.clamp_k * (a0 / 4.0) ** 2
        v_max = min(speeds.values())
        omega = {
            "stretch": math.sqrt(6.0 * sh.ks / m),
            "bend": 4.0 * math.sqrt(sh.bending_stiffness / m) / a0,
        }
        return cls(
            T_max=sh.ks * a0**2 / 16.0,
            v_max=v_max,
            d_max=v_max * dt,
            e_max=e_max,
            omega=omega,
            speed_limits=speeds,
        )

    def scene_causes(self, built: BuiltSystem) -> list[tuple[str, str]]:
        """What in the scene itself makes a healthy run impossible: (term, why and what to change).

        Parameters
        ----------
        built : BuiltSystem
            The system the bounds are of.

        Returns
        -------
        list of tuple (str, str)
            A time step beyond the lattice's stability limit (term stretch or bend), a thermostat
            hotter than T_max (temperature), a wall faster than its contact can be integrated
            (wall_moving); empty for a scene that can run.
        """
        sc = built.scene
        d = sc.dynamics
        out = []
        ws, wb = self.omega["stretch"], self.omega["bend"]
        w = math.hypot(ws, wb)
        if w * d.dt >= 2.0:
            term = "stretch" if ws >= wb else "bend"
            out.append(
                (
                    term,
                    f"dynamics.dt = {d.dt:g} tau is {w * d.dt / 2:.3g} times the stability limit "
                    f"2/omega = {2 / w:.3g} tau of the lattice's fastest vibration (omega^2 = 6 ks/m + "
                    f"16 kb/(m a0^2), ks = {sc.shell.ks:g}, kb = {sc.shell.bending_stiffness:.4g}); "
                    f"reduce dynamics.dt below {2 / w:.3g}",
                )
            )
        if d.temperature > self.T_max:
            out.append(
                (
                    "temperature",
                    f"dynamics.temperature = {d.temperature:g} is above T_max = ks a0^2/16 = "
                    f"{self.T_max:.4g}, where the bonds fluctuate by a quarter of their length; lower it",
                )
            )
        if "wall_moving" in built.groups and self.speed_limits.get("wall", 1.0) <= 0.0:
            out.append(
                (
                    "wall_moving",
                    f"walls.v = {sc.walls.v:g} sigma/tau is faster than a bead's contact with the wall can "
                    f"be integrated at dt = {d.dt:g}; reduce |walls.v| or dynamics.dt",
                )
            )
        return out


class BlowupCheck:
    """A run's blow-up check: :class:`BlowupBounds`' absolute bounds at every report from the first.

    In order: every energy, position and velocity finite; the kinetic temperature at most
    ``T_max``; every bead's displacement per step ``|v| dt`` at most ``d_max``; each force group's
    energy per bead at most its ``e_max``.  No bound depends on an earlier report, so a run that
    is blown up at its first report fails there.  The first bound broken raises
    :class:`SimulationBlowup` naming the term: the scene's own cause where it has one
    (:meth:`BlowupBounds.scene_causes`: a time step beyond the stability limit blames stretch or
    bend, a thermostat above T_max the temperature), else the force group whose energy per bead is
    nearest its bound (or the group broken).

    Parameters
    ----------
    built : BuiltSystem
        The system.
    """

    def __init__(self, built: BuiltSystem):
        self.built = built
        self.bounds = BlowupBounds.for_built(built)
        self._n = built.lattice.n_beads

    def check(self, s: Sample) -> None:
        """Check one state against the bounds.

        Parameters
        ----------
        s : Sample
            The state's sample; its velocities are read when it has them.

        Raises
        ------
        SimulationBlowup
            If a bound is broken.
        """
        b, n = self.bounds, self._n
        for name, e in s.energies.items():
            if not math.isfinite(e):
                self._fail(s, f"its energy is {e}", name)
        if not (math.isfinite(s.kinetic) and np.isfinite(s.positions).all()):
            self._fail(s, "positions or the kinetic energy are not finite")
        if s.velocities is not None and not np.isfinite(s.velocities).all():
            self._fail(s, "velocities are not finite")
        T = 2.0 * s.kinetic / (3 * n)
        if T > b.T_max:
            self._fail(s, f"the kinetic temperature {T:.4g} exceeds T_max = ks a0^2/16 = {b.T_max:.4g}")
        if s.velocities is not None:
            speed = float(np.sqrt((s.velocities**2).sum(axis=1)).max()) if n else 0.0
            if speed > b.v_max:
                d = self.built.scene.dynamics.dt
                limit = min(b.speed_limits, key=b.speed_limits.get)
                self._fail(
                    s,
                    f"a bead moves {speed * d:.4g} sigma per step (|v| = {speed:.4g}), more than d_max = "
                    f"{b.d_max:.4g} (the {limit} contact's limit)",
                )
        for name, bound in b.e_max.items():
            e = s.energies.get(name, 0.0) / n
            if e > bound:
                self._fail(s, f"its energy per bead {e:.4g} exceeds {bound:.4g}", name)

    def _fail(self, s: Sample, what: str, term: str | None = None):
        causes = self.bounds.scene_causes(self.built)
        if causes:
            blamed, why = causes[0]
        else:
            blamed = term or self._nearest(s)
            why = _cause(blamed, self.built)
        where = "" if term is None or term == blamed else f" ({term})"
        raise SimulationBlowup(s.step, s.time, blamed, f"{what}{where}; {why}")

    def _nearest(self, s: Sample) -> str:
        """The force group whose energy per bead is nearest its bound (bend: kb pi^2/2 per angle)."""
        n, b = self._n, self.bounds
        bounds = {**b.e_max, "bend": 1.5 * math.pi**2 * self.built.scene.shell.bending_stiffness}
        ratio = {
            g: abs(s.energies[g]) / n / bounds[g] if math.isfinite(s.energies[g]) else math.inf
            for g in s.energies
            if g in bounds and bounds[g] > 0
        }
        return max(ratio, key=ratio.get) if ratio else "the integrator"


def _cause(term: str, built: BuiltSystem) -> str:
    s, d = built.scene.shell, built.scene.dynamics
    if term in ("stretch", "bend"):
        w = math.hypot(math.sqrt(6 * s.ks / d.mass), 4 * math.sqrt(s.bending_stiffness / d.mass) / s.a0)
        return (
            f"the time step dt = {d.dt:g} tau is likely too large for ks = {s.ks:g}, kb = "
            f"{s.bending_stiffness:g}: the fastest lattice vibration has a period of about "
            f"{2 * math.pi / w:.3g} tau (stable below dt = {2 / w:.3g}); reduce dynamics.dt"
        )
    return (
        "overlap: beads were pushed into each other, the core or a wall (compression too fast, "
        "or dt too large for the contact stiffness); reduce walls.v or dynamics.dt"
    )
