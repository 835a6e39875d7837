"""The quasi-static protocol: the moving wall advances in adaptive increments, the shell relaxed to
mechanical equilibrium after each one.

:class:`Quasistatic` drives a Context: from a relaxed state at wall length L it moves the wall by
an increment dL, seeds an imperfection (:data:`IMPERFECTIONS`), relaxes (:func:`.relax.relax`:
every bead's force at most the tolerance, the two walls' imbalance at most tolerance sqrt(N)) and
compares the two relaxed states:

- **an event** (a snap) is an increment across which the energy fell below what the wall's work
  gives: the released energy D = W - dE, with W the trapezoid of the wall force over the increment
  and dE the change of the potential energy, exceeds ``EVENT_FRACTION`` |W| + tolerance dL.  On a
  smooth branch D is the trapezoid's error, O(dL^3 F''), far below it.  An increment with an
  event is refined: the state before it is put back and the increment halved, down to
  ``min_increment``; the event is then recorded (:class:`Event`) with the states on either side.
  The nearest wall position found to hold an event is kept (``bound``) until the run reaches it: the
  next rows go no more than half the way to it (a bisection toward the snap across rows, never a
  try past a position already known to snap), down to ``min_increment``.  Without it each row
  began at its own increment again, past the known snap: at full size half of one snap's last
  rows' evaluations went to such tries (docs/protocols.md).
- **the increment adapts** to the curvature of F(L): it is halved when the change of the stiffness
  -dF/dL from one increment to the next, times the increment, exceeds ``CURVATURE`` of the force
  (and when a relaxation did not converge), and doubled, up to ``increment``, when it is below a
  fifth of that.  |dk| dL is what the trapezoid's error dL^2 |dk| / 12 compares with the event's
  threshold 0.05 F dL: at ``CURVATURE`` = 0.05 a smooth branch stays at a twelfth of it, so it
  never passes for an event, and the increments shrink where the force curve bends (ahead of a
  snap, where dF/dL grows without bound) and grow where it is straight (an elastic branch).

Seeding: a perfect cylinder compressed along its axis stays on its symmetric branch past the
buckling load unless something breaks the symmetry.  Before each relaxation the state is kicked:
``"random"`` adds a seeded Gaussian displacement of rms ``imperfection_size`` (sigma) per bead and
axis (the seed from the scene's and the increment's numbers, so a rerun or a resume draws the same);
``"thermal"`` runs ``thermal_steps`` steps of the scene's Langevin dynamics at its temperature with
the wall held.  The relaxation then takes the shell back to its branch where that branch is stable,
and off it where it is not.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np
import openmm

from ..model.schema import IMPERFECTIONS
from .integrity import dataclass_from_json
from .relax import ENERGY_RESOLUTION, Relaxed, moving_beads, relax
from .stability import lowest_curvatures
from .static_friction import StaticFriction

__all__ = ["QuasistaticSettings", "Event", "Increment", "Quasistatic", "carried"]
#: An increment is an event when the energy it released exceeds this fraction of the wall's work.
EVENT_FRACTION = 0.05
#: The increment is halved when |change of -dF/dL| x increment exceeds this fraction of the force.
CURVATURE = 0.05
#: stability_check: a state is unstable when the lowest Ritz value of its Hessian is below this, in
#: epsilon/sigma^2 (a Ritz value bounds its eigenvalue from above; the shell's null symmetries are
#: projected out, run/stability.py).  Bent shells pressed on the core read -1e-3 to -4e-3 for many
#: rows (the half-size thick shell): modes too weak for a relaxation to the force tolerance to
#: follow, whose departures moved nothing.  At -1e-2 the first bifurcation of the thick shells is
#: seen within 1.5e-4 of L/L0 (their lowest eigenvalue falls by 0.08 to 0.2 per 1e-3 of L/L0).
UNSTABLE = -1e-2
#: stability_check: LOBPCG's block and iterations (block x (iterations + 1) Hessian-vector products,
#: two force evaluations each, 170 in all).  Measured on the small thick shell's straight state
#: (docs/protocols.md), the null symmetries projected out, from a random start: at L/L0 = 0.976,
#: where the bending pair's converged value is -0.152, 2 x 40 gives -0.127, 2 x 30 +0.007.  Each
#: test after the first starts from the last accepted state's Ritz vectors, so the iteration carries
#: on along the run (cold, 2 x 40 never saw the half-size shell's bend).
STABILITY_BLOCK, STABILITY_ITERATIONS = 2, 40
#: stability_check: an unstable state is moved along its lowest mode by this much (the largest bead
#: displacement, in sigma) before it is relaxed again.
DEPARTURE = 1e-2


def carried(
    x: np.ndarray,
    z_wall: float,
    dL: float,
    reach: float,
    direction: float = -1.0,
    free: np.ndarray | None = None,
) -> np.ndarray:
    """``x`` with the beads within ``reach`` ahead of a wall at ``z_wall`` that moves by ``dL`` (> 0)
    along ``direction`` (-1: toward lower z, into the shell) moved with it: the start of a try
    (:class:`Quasistatic`'s ``carry_range``; LAMMPS's side of the same path,
    omm_coreshell.validation.lammps_model).

    Parameters
    ----------
    x : ndarray, shape (n, 3)
        Positions, sigma.
    z_wall : float
        The wall's position before it moves, sigma.
    dL : float
        How far it moves, sigma.
    reach : float
        The wall's range, sigma.
    direction : float, default -1
        The sign of its motion along z.
    free : ndarray of bool, optional
        The beads that may move; default all.

    Returns
    -------
    ndarray
        A moved copy, or ``x`` itself where no bead is within reach.
    """
    ahead = direction * (x[:, 2] - z_wall)  # >= 0 ahead of a wall moving into the beads
    near = (ahead >= 0.0) & (ahead < reach)
    if free is not None:
        near &= free
    if not near.any():
        return x
    x = x.copy()
    x[near, 2] += direction * dL
    return x


@dataclass(frozen=True)
class QuasistaticSettings:
    """The settings of the quasi-static protocol (the scene's walls keys).

    Parameters
    ----------
    tolerance : float
        The largest force on a bead at a converged state, in epsilon/sigma.
    increment : float
        The largest increment of the wall, in sigma.
    min_increment : float
        The smallest: events are located to within it, in sigma.
    imperfection : str
        "random" or "thermal".
    imperfection_size : float
        The rms of the random displacement per bead and axis, in sigma ("random").
    thermal_steps : int
        Steps of dynamics at the scene's temperature before each relaxation ("thermal").
    max_evaluations : int
        Force evaluations at most per relaxation.
    seed : int
        The random seed ("random").
    stability_check : bool
        Whether each relaxed state is tested for a negative Hessian eigenvalue (see :class:`Quasistatic`).
    """

    tolerance: float = 1e-2
    increment: float = 0.1
    min_increment: float = 1e-4
    imperfection: str = "random"
    imperfection_size: float = 1e-3
    thermal_steps: int = 100
    max_evaluations: int = 100_000
    seed: int = 1
    stability_check: bool = False

    @classmethod
    def for_scene(cls, built) -> "QuasistaticSettings":
        """The settings of a built scene's walls keys (increments in L/L0 turned into sigma).

        Parameters
        ----------
        built : BuiltSystem
            The system; its scene has walls.protocol = "quasistatic".

        Returns
        -------
        QuasistaticSettings
            The settings.
        """
        scene = built.scene
        q = scene.walls.quasistatic
        length = built.lattice.length
        return cls(
            tolerance=q["force_tolerance"],
            increment=q["increment"] * length,
            min_increment=q["min_increment"] * length,
            imperfection=q["imperfection"],
            imperfection_size=q["imperfection_size"],
            thermal_steps=q["thermal_steps"],
            seed=scene.dynamics.seed,
            stability_check=q["stability_check"],
        )

    def __post_init__(self):
        if self.imperfection not in IMPERFECTIONS:
            raise ValueError(f"imperfection must be one of {IMPERFECTIONS}, got {self.imperfection!r}")
        if not (0 < self.min_increment <= self.increment):
            raise ValueError(
                f"need 0 < min_increment <= increment, got {self.min_increment} and {self.increment}"
            )
        if self.tolerance <= 0:
            raise ValueError(f"tolerance must be positive, got {self.tolerance}")


@dataclass
class Event:
    """A snap: an increment of at most min_increment across which energy was released.

    Parameters
    ----------
    index : int
        The increment's number.
    L_before, L_after : float
        The wall length before and after, in sigma.
    F_before, F_after : float
        The moving wall's force before and after, in epsilon/sigma.
    released : float
        The energy released, W - dE, in epsilon.
    jump : float
        The largest displacement of a bead across the increment, in sigma.
    """

    index: int
    L_before: float
    L_after: float
    F_before: float
    F_after: float
    released: float
    jump: float


@dataclass
class Increment:
    """One accepted increment: the relaxed state's numbers (a row of report.csv).

    Parameters
    ----------
    index : int
        The increment's number (0: the relaxed start).
    L : float
        The wall length, in sigma.
    dL : float
        The increment taken (0 at the start), in sigma.
    relaxed : Relaxed
        The relaxation's result.
    F_wall, F_wall_fixed : float
        The walls' forces, in epsilon/sigma.
    evaluations : int
        Force evaluations spent on this increment, tries included.
    tries : int
        Relaxations tried (refinements and retries included).
    released : float
        W - dE - W_f over the increment, in epsilon (W_f: the friction's work, 0 without friction).
    event : Event or None
        The event, if the increment was one.
    friction_work : float
        The work dissipated by Coulomb friction since the start, in epsilon (0 without friction).
    friction_core_z : float
        The z component of the core's friction force on the shell, in epsilon/sigma.
    curvature : float
        With stability_check: the lowest Ritz value of the Hessian at the accepted try's relaxed state,
        before any departure, in epsilon/sigma^2; NaN without it.
    departed : bool
        With stability_check: whether that state was unstable and the shell was moved off it along
        its lowest mode and relaxed again (a bifurcation, located within min_increment).
    """

    index: int
    L: float
    dL: float
    relaxed: Relaxed
    F_wall: float
    F_wall_fixed: float
    evaluations: int
    tries: int
    released: float
    event: Event | None = None
    friction_work: float = 0.0
    friction_core_z: float = 0.0
    curvature: float = math.nan
    departed: bool = False


@dataclass
class _Point:
    L: float
    z: float
    energy: float
    F: float
    positions: np.ndarray
    stiffness: float | None = None


@dataclass
class _Progress:
    """What a resume needs beyond the Context (saved beside the checkpoint)."""

    index: int = 0
    dL: float = 0.0
    stiffness: float | None = None
    evaluations: int = 0
    events: list = field(default_factory=list)
    friction_work: float = 0.0
    friction_core_z: float = 0.0
    #: The seed of the random imperfections where the scene's is 0 ("a different one every run"):
    #: drawn once, kept for a resume.
    seed: int | None = None
    #: Whether the relaxations are preconditioned (run/precondition.py); None in the state of a run
    #: begun before this was recorded (2026-12-17), whose relaxations were not.
    preconditioned: bool | None = None
    #: stability_check: whether the last accepted state was found unstable (and the shell moved off
    #: it): an instability that is not new is left at once, without refining the increment again.
    unstable: bool = False
    #: The nearest wall position (the parameter's value, sigma) ahead of the accepted state where a
    #: try was an event; None where none is known (a run begun before it was kept: 2026-12-18).
    bound: float | None = None


class Quasistatic:
    """The quasi-static protocol on a Context (see the module docstring).

    Parameters
    ----------
    context : openmm.Context
        The live context, at the state to start from.
    settings : QuasistaticSettings
        The protocol's settings.
    length : callable
        ``length(z)``: the wall length L of a wall position z (BuiltSystem.wall_length).
    groups : dict
        Force group of "wall_moving" and (optionally) "wall_fixed".
    parameter : str, default "wall_moving_z"
        The Context parameter that places the moving wall.
    direction : float, default -1
        The sign of the wall's motion (-1 compresses).
    friction : StaticFriction, optional
        Coulomb friction over each increment (run/static_friction.py); None: none.
    force_floor : float, optional
        A lower bound of the moving wall's force F (0 for the shells' walls, which only push).  With
        it a try that will be refined is stopped as soon as it is certainly an event (see
        :meth:`_certain_event`): the accepted increments are the same, for fewer evaluations.
        None: every try is relaxed to the end.
    precondition : callable, optional
        The relaxations' preconditioner (:func:`.precondition.shell_preconditioner` for a shell;
        :func:`.relax.relax`).  None: none.
    carry_range : float, optional
        The moving wall's range (sigma; the shells' ``walls.range``): before each try the beads within
        it ahead of a wall that moves into the shell are moved with the wall, the relaxation's start.
        Without it a try longer than the end ring's gap to the wall starts from beads inside the
        wall's core (energies of 1e20 and more) and the relaxation gives up at once.  None: the beads
        start where they were.
    bracket : bool, default True
        Keep the nearest wall position where a try was an event and bisect toward it across rows
        (the module docstring).  False: each row's first try is its increment, wherever earlier
        tries snapped (the protocol before 2026-12-18; tests/run/test_quasistatic.py compares the two).

    Attributes
    ----------
    events : list of Event
        The events so far.
    evaluations : int
        Force evaluations so far.
    """

    def __init__(
        self,
        context: openmm.Context,
        settings: QuasistaticSettings,
        length,
        groups: dict,
        parameter: str = "wall_moving_z",
        direction: float = -1.0,
        friction: StaticFriction | None = None,
        force_floor: float | None = None,
        precondition=None,
        carry_range: float | None = None,
        bracket: bool = True,
    ):
        self.context, self.settings, self.length = context, settings, length
        self.bracket, self.carry_range = bool(bracket), carry_range
        self.precondition = precondition
        self.free = moving_beads(context)  # read once: a call per particle
        self.friction, self.force_floor = friction, force_floor
        self.groups, self.parameter, self.direction = groups, parameter, float(direction)
        self.progress = _Progress(dL=settings.increment, preconditioned=precondition is not None)
        if settings.seed == 0:  # as dynamics.seed = 0 gives the thermostat: a different one every run
            self.progress.seed = int(np.random.SeedSequence().generate_state(1)[0] % (2**31 - 1)) + 1
        self._point: _Point | None = None
        #: stability_check: the Ritz vectors of the last accepted state, the next test's start
        self._ritz: np.ndarray | None = None

    @classmethod
    def for_scene(cls, built, context: openmm.Context, *, friction=None, precondition=None) -> "Quasistatic":
        """The protocol of a built shell scene on its Context: the walls keys' settings, the wall's
        length and groups, its direction from walls.v, the walls' force floor (they only push: F >= 0)
        and their range as ``carry_range``.

        Parameters
        ----------
        built : BuiltSystem
            The system; its scene has walls.protocol = "quasistatic".
        context : openmm.Context
            Its Context, at the state to start from.
        friction : StaticFriction, optional
            The scene's friction (:meth:`.static_friction.StaticFriction.for_scene`); None: none.
        precondition : callable, optional
            The relaxations' preconditioner (:func:`.precondition.shell_preconditioner`); None: none.

        Returns
        -------
        Quasistatic
        """
        w = built.scene.walls
        return cls(
            context,
            QuasistaticSettings.for_scene(built),
            built.wall_length,
            built.groups,
            direction=math.copysign(1.0, w.v),
            friction=friction,
            force_floor=0.0,
            precondition=precondition,
            carry_range=w.range,
        )

    # State ---------------------------------------------------------------------------------
    @property
    def events(self) -> list[Event]:
        return [Event(**e) for e in self.progress.events]

    @property
    def evaluations(self) -> int:
        return self.progress.evaluations

    @property
    def L(self) -> float:
        return self.length(self.context.getParameter(self.parameter))

    def state_dict(self) -> dict:
        """What a resume needs beyond the Context's checkpoint (JSON-serialisable)."""
        return asdict(self.progress)

    def load_state_dict(self, data: dict) -> None:
        """Continue from :meth:`state_dict`'s output (the Context restored to the same increment).

        Raises
        ------
        ValueError
            Naming the field, if one is of the wrong type, not finite or out of its range (the
            increment outside [min_increment, increment], a count below zero, an event damaged).
        """
        p = dataclass_from_json(_Progress, data)
        s = self.settings
        if not s.min_increment * (1 - 1e-9) <= p.dL <= s.increment * (1 + 1e-9):
            raise ValueError(f"increment dL = {p.dL} outside [{s.min_increment}, {s.increment}]")
        for name in ("index", "evaluations"):
            if getattr(p, name) < 0:
                raise ValueError(f"field {name!r} is {getattr(p, name)}, below 0")
        for e in p.events:
            dataclass_from_json(Event, e)
        self.progress = p
        self._point = None

    def arrays(self) -> dict:
        """What a resume needs beyond :meth:`state_dict` that is an array: the stability test's last
        Ritz vectors (its next start), where there are any."""
        return {} if self._ritz is None else {"ritz": self._ritz}

    def load_arrays(self, arrays: dict) -> None:
        """Continue from :meth:`arrays`' output.

        Raises
        ------
        ValueError
            If the Ritz vectors are not of this shell's moving beads and the test's block.
        """
        ritz = arrays.get("ritz")
        shape = (int(self.free.sum()), 3, STABILITY_BLOCK)
        if ritz is not None and ritz.shape != shape:
            raise ValueError(f"Ritz vectors of shape {ritz.shape}, not {shape}: another run's")
        self._ritz = ritz

    # The protocol --------------------------------------------------------------------------
    def _wall_forces(self) -> tuple[float, float]:
        out = []
        for name in ("wall_moving", "wall_fixed"):
            if name not in self.groups:
                out.append(math.nan)
                continue
            f = self.context.getState(getForces=True, groups={self.groups[name]}).getForces(asNumpy=True)
            out.append(float(f._value[:, 2].sum()))
        return -out[0], out[1]

    def _here(self, energy: float) -> _Point:
        z = self.context.getParameter(self.parameter)
        x = self.context.getState(getPositions=True).getPositions(asNumpy=True)._value.copy()
        return _Point(self.length(z), z, energy, self._wall_forces()[0], x, self.progress.stiffness)

    def _relax(self, extra=None, stop=None) -> Relaxed:
        s = self.settings
        return relax(
            self.context,
            s.tolerance,
            max_evaluations=s.max_evaluations,
            extra=extra,
            stop=stop,
            precondition=self.precondition,
            free=self.free,
        )

    def _certain_event(self, before: _Point, dL: float):
        """``stop(energy)`` for a try of increment dL that will be refined if it is an event: True once
        the relaxation's energy shows that it is one, whatever the rest of the relaxation does.

        The try is an event when W - dE > EVENT_FRACTION |W| + tolerance dL, W = (F_before + F) dL / 2
        (advance).  Where the wall's force is at least ``force_floor`` and F_before + force_floor >= 0,
        W >= (F_before + force_floor) dL / 2 >= 0, and the final energy is at most the present one
        (plus rounding: ENERGY_RESOLUTION per remaining evaluation), so W - dE - EVENT_FRACTION W
        is bounded below by what the present energy gives.  None where no such bound holds (no floor,
        or the wall moving out: then W <= 0).
        """
        if self.force_floor is None:
            return None
        moved = before.L - self.length(before.z + self.direction * dL)
        low = 0.5 * (before.F + self.force_floor) * moved
        if moved <= 0 or low < 0:
            return None
        s = self.settings
        need = s.tolerance * dL - before.energy

        def stop(energy: float) -> bool:
            rounding = s.max_evaluations * ENERGY_RESOLUTION * max(abs(energy), 1.0)
            return (1.0 - EVENT_FRACTION) * low - energy - rounding > need

        return stop

    def start(self) -> Increment:
        """Relax the starting state (no imperfection): increment 0."""
        r = self._relax()
        self.progress.evaluations += r.evaluations
        self._point = self._here(r.energy)
        F, Ff = self._wall_forces()
        return Increment(self.progress.index, self._point.L, 0.0, r, F, Ff, r.evaluations, 1, 0.0)

    @property
    def _random_seed(self) -> int:
        """The seed of the random draws: the scene's, or the one drawn for dynamics.seed = 0."""
        return self.progress.seed if self.progress.seed is not None else self.settings.seed

    def _seed(self, index: int, attempt: int) -> None:
        s = self.settings
        if s.imperfection == "thermal":
            self.context.getIntegrator().step(s.thermal_steps)
            return
        rng = np.random.default_rng([self._random_seed, index, attempt])
        x = self.context.getState(getPositions=True).getPositions(asNumpy=True)._value
        self.context.setPositions(x + self.free[:, None] * rng.normal(0.0, s.imperfection_size, x.shape))

    def _carry(self, before: _Point, dL: float) -> None:
        """Move the beads within carry_range ahead of the moving wall with it (see ``carry_range``)."""
        if self.carry_range is None or dL <= 0:
            return
        x = carried(before.positions, before.z, dL, self.carry_range, self.direction, self.free)
        if x is not before.positions:
            self.context.setPositions(x)

    def _to_bound(self, before: _Point) -> float | None:
        """How far the wall is from the known snap (``bound``) at ``before``, sigma; None: none known."""
        bound = self.progress.bound
        return None if bound is None else self.direction * (bound - before.z)

    def _first_try(self, before: _Point, dL: float) -> float:
        """The row's first increment: ``dL``, or half the way to the known snap (``bound``) where that
        is shorter (not below min_increment)."""
        ahead = self._to_bound(before)
        if not self.bracket or ahead is None:
            return dL
        return min(dL, max(0.5 * ahead, self.settings.min_increment))

    def _snapped_at(self, before: _Point, dL: float) -> None:
        """A try of dL from ``before`` was an event: keep its wall position where it is the nearest."""
        z = before.z + self.direction * dL
        bound = self.progress.bound
        if self.bracket and (bound is None or self.direction * (z - bound) < 0):
            self.progress.bound = z

    def _smaller(self, before: _Point, dL: float) -> float:
        """Put the state before the increment back; the next try's increment, halved (a refinement)."""
        self._put_back(before)
        return max(0.5 * dL, self.settings.min_increment)

    def _put_back(self, point: _Point) -> None:
        self.context.setParameter(self.parameter, point.z)
        self.context.setPositions(point.positions)
        self.context.setVelocities(np.zeros_like(point.positions))

    def advance(self) -> Increment:
        """Take the next increment (refined where it holds an event); return it.

        Returns
        -------
        Increment
            The accepted increment.
        """
        if self._point is None:
            e = self.context.getState(getEnergy=True).getPotentialEnergy()._value
            self._point = self._here(e)
        s, p = self.settings, self.progress
        before = self._point
        index = p.index + 1
        dL = self._first_try(before, p.dL)
        spent = tries = 0
        # Coulomb friction from the state before the increment: its anchors and normal forces
        friction = self.friction.start(self.context) if self.friction is not None else None
        term = friction.term if friction is not None else None
        while True:
            tries += 1
            self.context.setParameter(self.parameter, before.z + self.direction * dL)
            self._carry(before, dL)
            self._seed(index, tries)
            refinable = dL > s.min_increment * (1 + 1e-9)
            r = self._relax(term, self._certain_event(before, dL) if refinable else None)
            if r.stopped:  # certainly an event: refine without finishing this relaxation
                spent += r.evaluations
                self._snapped_at(before, dL)
                dL = self._smaller(before, dL)
                continue
            spent += r.evaluations + 2  # the relaxation's, and the two walls' forces
            F, Ff, L, released, is_event = self._compare(before, r, dL)
            if (is_event or not r.converged) and refinable:
                if is_event and r.converged:  # (a try the relaxation gave up on is no snap)
                    self._snapped_at(before, dL)
                dL = self._smaller(before, dL)
                continue
            curvature, departed, ritz = math.nan, False, None
            if s.stability_check and r.converged:
                c = self._curvatures(index, tries)
                spent += c.evaluations
                curvature, ritz = c.lowest, c.vectors
                if curvature < UNSTABLE:
                    if refinable and not p.unstable:  # a new instability: locate it as a snap is
                        dL = self._smaller(before, dL)
                        continue
                    self._depart(c, index, tries)
                    r = self._relax(term)
                    spent += r.evaluations + 2
                    F, Ff, L, released, is_event = self._compare(before, r, dL)
                    departed = True
            break
        if ritz is not None:
            self._ritz = ritz
        x = self.context.getState(getPositions=True).getPositions(asNumpy=True)._value
        energy = r.energy  # the potential energy (r.energy holds the friction term too)
        if friction is not None:
            dissipated = friction.work(x)
            energy -= dissipated
            p.friction_work += dissipated
            p.friction_core_z = friction.core_axial(x)
        stiffness = (F - before.F) / (before.L - L)
        event = None
        if is_event:
            jump = float(np.sqrt(((x - before.positions) ** 2).sum(axis=1)).max())
            event = Event(index, before.L, L, before.F, F, released, jump)
            p.events.append(asdict(event))
        new_branch = is_event or (departed and not p.unstable)
        ahead = self._to_bound(before)
        if new_branch or (ahead is not None and ahead <= dL * (1 + 1e-9)):
            p.bound = None  # it snapped, or the row reached the position without snapping
        p.unstable = departed
        if new_branch:
            p.stiffness = None  # the branch after a snap or a bifurcation is a new one
            p.dL = s.min_increment
        else:
            if before.stiffness is None:
                p.dL = dL  # no curvature yet
            else:
                bend = abs(stiffness - before.stiffness) * dL
                force = max(abs(F), abs(before.F), s.tolerance)
                if not r.converged or bend > CURVATURE * force:
                    p.dL = max(0.5 * dL, s.min_increment)
                elif bend < 0.2 * CURVATURE * force:
                    p.dL = min(2.0 * dL, s.increment)
                else:
                    p.dL = dL
            p.stiffness = stiffness
        p.index = index
        p.evaluations += spent
        self._point = _Point(L, self.context.getParameter(self.parameter), energy, F, x.copy(), p.stiffness)
        return Increment(
            index,
            L,
            dL,
            r,
            F,
            Ff,
            spent,
            tries,
            released,
            event,
            p.friction_work,
            p.friction_core_z,
            curvature,
            departed,
        )

    def _compare(self, before: _Point, r: Relaxed, dL: float):
        """(F, F_fixed, L, released, is_event) of the relaxed state r against the state before the
        increment."""
        F, Ff = self._wall_forces()
        L = self.length(self.context.getParameter(self.parameter))
        work = 0.5 * (before.F + F) * (before.L - L)
        released = work - (r.energy - before.energy)
        return F, Ff, L, released, released > EVENT_FRACTION * abs(work) + self.settings.tolerance * dL

    def _curvatures(self, index: int, attempt: int):
        """The lowest Ritz values of the Hessian at the Context's state (run/stability.py), its null
        symmetries projected out, from the last accepted state's Ritz vectors (a random block seeded by
        the increment and the try at the first test)."""
        return lowest_curvatures(
            self.context,
            self.free,
            self.precondition,
            block=STABILITY_BLOCK,
            iterations=STABILITY_ITERATIONS,
            seed=[self._random_seed, index, attempt, 1],
            start=self._ritz,
        )

    def _depart(self, c, index: int, attempt: int) -> None:
        """Move the shell along the lowest Ritz vector of c, by DEPARTURE at the bead that moves most,
        in a direction drawn from the increment's seed (the two are alike for a symmetric shell)."""
        sign = 1.0 if np.random.default_rng([self._random_seed, index, attempt, 2]).random() < 0.5 else -1.0
        v = c.vectors[:, :, 0]
        x = self.context.getState(getPositions=True).getPositions(asNumpy=True)._value.copy()
        x[self.free] += sign * DEPARTURE / float(np.sqrt((v**2).sum(axis=1)).max()) * v
        self.context.setPositions(x)
