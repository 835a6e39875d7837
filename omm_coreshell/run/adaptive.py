"""The adaptive protocol: Langevin dynamics at the scene's temperature with a wall speed that follows what
the shell is doing.

:class:`AdaptiveWall` moves the wall like the steady protocol's driver (every ``update_interval``
steps the wall is set to its position at the middle of the chunk), but its speed is chosen anew every
``control_interval`` steps, from three measurements of the state:

- **hold** (speed 0) while the kinetic energy is above thermal: K exceeds its expected value,
  1.5 N T plus the drift energy M v^2 / 6 of a shell whose velocity runs linearly from 0 at the fixed
  wall to v at the moving one, by more than ``HOLD_SIGMAS`` of its thermal spread sqrt(1.5 N) T
  (the canonical ensemble's).  An event (a snap, a fold) turns stored energy into motion; the wall
  waits until the thermostat has taken it out, i.e. until K is within ``RESUME_SIGMAS`` of thermal.
- **hold** while the two walls disagree: the imbalance F_wall - F_wall_fixed, less the Langevin drag
  gamma M |v| / 2 on a shell whose centre moves at v/2 (the steady imbalance), exceeds
  ``HOLD_SIGMAS`` of its own rms, measured while the wall loads (from ``FIT_POINTS`` control points
  on), and until it is back within ``RESUME_SIGMAS``: the shell is not in (quasi-static) equilibrium.
- **slow** (speed ``SLOW`` v) where the shell softens: the stiffness -dF/dL, fitted over the last
  ``FIT_POINTS`` control points (at least 3, none before the last hold), has fallen below ``SOFT``
  of the stiffest measured (the elastic branch's), and while it stays there.
- otherwise **load** at the scene's speed v.

With T = 0 the thermal spread is zero; the drift energy at full speed then stands in for it.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np
import openmm

from .integrity import dataclass_from_json, json_is

__all__ = ["AdaptiveSettings", "AdaptiveWall", "HOLD_SIGMAS", "RESUME_SIGMAS", "SOFT", "SLOW"]

#: Hold when the kinetic energy exceeds its expected value by this many of its thermal spreads.
HOLD_SIGMAS = 5.0
#: Resume once it is back within this many.
RESUME_SIGMAS = 2.0
#: Slow down where the stiffness falls below this fraction of the elastic branch's.
SOFT = 0.5
#: The slow speed, as a fraction of walls.v.
SLOW = 0.1
#: Control points in the stiffness fit.
FIT_POINTS = 5
#: The modes, as report.csv's ``mode`` column writes them.
MODES = ("load", "slow", "hold")


@dataclass(frozen=True)
class AdaptiveSettings:
    """The adaptive protocol's settings.

    Parameters
    ----------
    v : float
        The loading speed (walls.v), in sigma/tau.
    update_interval : int
        Steps per chunk of constant wall position (walls.update_interval).
    control_interval : int
        Steps between decisions (a multiple of ``update_interval``).
    temperature : float
        The thermostat's reduced temperature.
    friction : float
        Its friction, in 1/tau.
    mass : float
        The shell's mass (all beads), in m.
    n_beads : int
        Beads that move.
    dt : float
        The time step, in tau.
    """

    v: float
    update_interval: int
    control_interval: int
    temperature: float
    friction: float
    mass: float
    n_beads: int
    dt: float

    def __post_init__(self):
        if self.control_interval % self.update_interval:
            raise ValueError(
                f"control_interval ({self.control_interval}) must be a multiple of update_interval "
                f"({self.update_interval})"
            )


@dataclass
class _Control:
    z: float  # the wall at the start of the current chunk
    v: float = 0.0  # the speed of the current chunk
    mode: str = "load"
    held: float = 0.0  # time held in all, tau
    holds: int = 0  # holds begun
    kinetic_sigmas: float = 0.0
    imbalance: float = 0.0  # F_wall - F_wall_fixed - drag at the last control point
    noise: float = 0.0  # the imbalance's mean square while loading
    noise_points: int = 0
    stiffness: float | None = None
    reference: float = 0.0
    history: list = field(default_factory=list)  # (L, F) at the last control points while moving


class AdaptiveWall:
    """Moves the wall at a speed chosen from the shell's state; an OpenMM reporter.

    Parameters
    ----------
    settings : AdaptiveSettings
        The protocol's settings.
    z0 : float
        The moving wall's position at the start, in sigma.
    length : callable
        ``length(z)``: the wall length of a wall position (BuiltSystem.wall_length).
    groups : dict
        Force groups of "wall_moving" and "wall_fixed".
    parameter : str, default "wall_moving_z"
        The Context parameter of the moving wall.
    """

    def __init__(
        self, settings: AdaptiveSettings, z0: float, length, groups: dict, parameter="wall_moving_z"
    ):
        self.settings, self.length, self.groups, self.parameter = settings, length, groups, parameter
        self.interval = settings.update_interval
        self.control = _Control(z=z0, v=settings.v)

    # What a resume needs beyond the Context
    def state_dict(self) -> dict:
        """The controller's state (JSON-serialisable)."""
        return asdict(self.control)

    def load_state_dict(self, data: dict) -> None:
        """Continue from :meth:`state_dict`'s output.

        Raises
        ------
        ValueError
            Naming the field, if one is of the wrong type or not finite, the mode is none of
            :data:`MODES` or the history holds anything but (L, F) pairs of numbers.
        """
        control = dataclass_from_json(_Control, data)
        if control.mode not in MODES:
            raise ValueError(f"field 'mode' is {control.mode!r}, not one of {', '.join(MODES)}")
        for point in control.history:
            if not (isinstance(point, list) and len(point) == 2 and all(json_is(v, float) for v in point)):
                raise ValueError(f"field 'history' holds {point!r}, not an (L, F) pair")
        control.history = [tuple(p) for p in control.history]
        self.control = control

    @property
    def L(self) -> float:
        """The wall length at the current chunk's start."""
        return self.length(self.control.z)

    # Measurements -------------------------------------------------------------------------
    def measure(self, context: openmm.Context) -> dict:
        """The kinetic energy's excess in thermal spreads, the walls' relative imbalance, the forces."""
        s, c = self.settings, self.control
        kinetic = context.getState(getEnergy=True).getKineticEnergy()._value
        forces = {}
        for name in ("wall_moving", "wall_fixed"):
            f = context.getState(getForces=True, groups={self.groups[name]}).getForces(asNumpy=True)
            forces[name] = float(f._value[:, 2].sum())
        F, F_fixed = -forces["wall_moving"], forces["wall_fixed"]
        T = s.temperature
        drift = s.mass * c.v**2 / 6.0
        spread = math.sqrt(1.5 * s.n_beads) * T
        if spread == 0.0:  # athermal: the drift at full speed stands in for the thermal spread
            spread = max(s.mass * s.v**2 / 6.0, 1e-12)
        expected = 1.5 * s.n_beads * T + drift
        drag = s.friction * s.mass * abs(c.v) / 2.0
        return {"kinetic_sigmas": (kinetic - expected) / spread, "imbalance": F - F_fixed - drag, "F": F}

    def decide(self, m: dict) -> str:
        """The mode for the next control interval from the measurements ``m`` (see the module docstring)."""
        c = self.control
        c.kinetic_sigmas, c.imbalance = m["kinetic_sigmas"], m["imbalance"]
        sigmas = RESUME_SIGMAS if c.mode == "hold" else HOLD_SIGMAS
        hot = m["kinetic_sigmas"] > sigmas
        unbalanced = c.noise_points >= FIT_POINTS and m["imbalance"] ** 2 > sigmas**2 * c.noise
        if hot or unbalanced:
            return "hold"
        if c.mode != "hold":
            c.noise_points += 1
            c.noise += (m["imbalance"] ** 2 - c.noise) / min(c.noise_points, 20)
            c.history = (c.history + [(self.L, m["F"])])[-FIT_POINTS:]
        c.stiffness = None
        if len(c.history) >= 3:
            L, F = np.array(c.history).T
            if np.ptp(L) > 0:
                c.stiffness = float(-np.polyfit(L, F, 1)[0])
                c.reference = max(c.reference, c.stiffness)
        if c.stiffness is not None and c.reference > 0 and c.stiffness < SOFT * c.reference:
            return "slow"
        return "load"

    # OpenMM's reporter protocol -----------------------------------------------------------
    def describeNextReport(self, simulation):
        """OpenMM's reporter protocol: every update_interval steps, nothing in the State."""
        steps = self.interval - simulation.currentStep % self.interval
        return {"steps": steps, "periodic": False, "include": []}

    def report(self, simulation, state):
        """OpenMM's reporter protocol: :meth:`chunk_done`."""
        self.chunk_done(simulation.context, simulation.currentStep)

    def apply(self, context: openmm.Context) -> None:
        """Set the wall at the middle of the chunk that starts now."""
        c, s = self.control, self.settings
        context.setParameter(self.parameter, c.z + c.v * 0.5 * s.update_interval * s.dt)

    def chunk_done(self, context: openmm.Context, step: int) -> None:
        """A chunk has run: move the wall's start on, decide at a control step, set the next chunk."""
        c, s = self.control, self.settings
        chunk_time = s.update_interval * s.dt
        c.z += c.v * chunk_time
        if c.v == 0.0:
            c.held += chunk_time
        if step % s.control_interval == 0:
            mode = self.decide(self.measure(context))
            if mode == "hold" and c.mode != "hold":
                c.holds += 1
                c.history = []  # the shell leaves its branch: fit the stiffness anew after the hold
            c.mode = mode
            c.v = {"load": s.v, "slow": SLOW * s.v, "hold": 0.0}[mode]
        self.apply(context)

    def close(self) -> None:
        """Nothing to close."""
