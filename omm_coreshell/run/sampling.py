"""What a report reads from a Context, and the blow-up check.

- :func:`sample` reads every energy component (one ``getState`` per force group: each
  evaluates that group only) and the walls' forces into a :class:`Sample`, once per report,
  never every step.
- :data:`COLUMNS` is the single list of report.csv's columns: (name, unit, getter).
- :class:`EnergyBudget` checks each report for a blow-up and raises :class:`SimulationBlowup`.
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
    "EnergyBudget",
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
    """The integration produced NaN or an energy explosion.

    Parameters
    ----------
    step : int
        The step of the report that found it.
    time : float
        Its time, in tau.
    term : str
        The force group name the failure is blamed on.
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


class EnergyBudget:
    """The blow-up check of a run, by energy balance.

    An integration that blows up makes energy from nothing; a physical run cannot.  From the first
    report on, the total energy may rise only by the work the moving wall does on the shell,
    W = sum of (F_wall averaged over the interval) * (shortening of L), plus a thermal allowance
    1.5 N T_lim (T_lim = max(100 T*, 10)) for what the thermostat may add, plus 10% of |W| for
    the trapezoid rule on a fluctuating force.  A hot state is no blow-up by itself: a buckling
    shell, or a released one, turns stored elastic energy into heat.  Non-finite energies or
    positions fail at once.

    Parameters
    ----------
    built : BuiltSystem
        The system (its bead count and temperature set the thermal allowance).
    """

    def __init__(self, built: BuiltSystem):
        self.built = built
        self.reference: float | None = None
        self.work = 0.0
        self._last: tuple | None = None
        d = built.scene.dynamics
        self.allowance = 1.5 * built.lattice.n_beads * max(100.0 * d.temperature, 10.0)

    def check(self, s: Sample, row: dict) -> None:
        """Check one report against the budget; the first report sets the reference energy.

        Parameters
        ----------
        s : Sample
            The report's sample.
        row : dict
            The report's row; needs E_total (epsilon), L (sigma) and F_wall (epsilon/sigma).

        Raises
        ------
        SimulationBlowup
            If an energy or a position is not finite, or the total energy exceeds the budget.
        """
        for name, e in s.energies.items():
            if not math.isfinite(e):
                raise SimulationBlowup(s.step, s.time, name, _cause(name, self.built))
        e, L, F = row["E_total"], row["L"], row["F_wall"]
        if not math.isfinite(e) or not np.isfinite(s.positions).all():
            worst = max(s.energies, key=lambda g: abs(s.energies[g]))
            raise SimulationBlowup(
                s.step, s.time, worst, "positions or energies are not finite; " + _cause(worst, self.built)
            )
        if self.reference is None:
            self.reference, self._last = e, (L, F)
            return
        if math.isfinite(L) and math.isfinite(self._last[0]):
            self.work += 0.5 * (F + self._last[1]) * (self._last[0] - L)
        self._last = (L, F)
        budget = self.reference + max(self.work, 0.0) + 0.1 * abs(self.work) + self.allowance
        if e > budget:
            worst = max(s.energies, key=lambda g: abs(s.energies[g]))
            raise SimulationBlowup(
                s.step,
                s.time,
                worst,
                f"the total energy {e:.4g} exceeds what the first report's {self.reference:.4g}, "
                f"the wall's work {self.work:.4g} and the thermostat allow ({budget:.4g}); "
                + _cause(worst, self.built),
            )


def _cause(term: str, built: BuiltSystem) -> str:
    s, d = built.scene.shell, built.scene.dynamics
    if term in ("stretch", "bend"):
        period = 2 * math.pi / math.sqrt(12 * s.ks / d.mass)
        return (
            f"the time step dt = {d.dt:g} tau is likely too large for ks = {s.ks:g}, kb = "
            f"{s.bending_stiffness:g}: the fastest lattice vibration has a period of about {period:.3g} tau; "
            "reduce dynamics.dt"
        )
    return (
        "overlap: beads were pushed into each other, the core or a wall (compression too fast, "
        "or dt too large for the contact stiffness); reduce walls.v or dynamics.dt"
    )
