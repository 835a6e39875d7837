"""Drivers: reporters (:class:`~omm_coreshell.run.reporters.Reporter`) that change the Context as
the run goes.

- :class:`WallReporter` moves the wall at constant velocity (``wall_moving_z``).
- :class:`PermanentSetReporter` moves the rest angles of a ``permanent_set`` shell
  (model/plasticity.py has the rule).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import openmm

from ..model.lattice import angles_of
from ..model.plasticity import PERMANENT_SET_INTERVAL, bend_force, permanent_set, set_bend_rest_angles
from .folder import REST_ANGLES_FILE, load_rest_angles, save_rest_angles
from .reporters import Reporter

__all__ = ["WallReporter", "PermanentSetReporter"]


class WallReporter(Reporter):
    """Moves the wall at constant velocity: an OpenMM reporter.

    Every ``interval`` steps it sets ``wall_moving_z`` to its exact value at the
    middle of the next chunk, z(t) = z0 + v (t - t0); within a chunk the wall
    stands still.  The largest error of the wall position is |v| dt interval / 2
    (2.5e-7 sigma at the study's v = -1e-4, dt = 5e-4 and the default 10
    steps).  With openmm.app.Simulation, call ``attach(simulation)``: it sets
    the first chunk's position and appends the driver to the reporters.

    Parameters
    ----------
    z0 : float
        z of the moving wall at ``t0``, in sigma.
    v : float
        Its velocity, in sigma/tau.
    interval : int
        Steps per chunk (walls.update_interval).
    t0 : float, default 0.0
        The time at which the wall is at ``z0``, in tau.
    """

    def __init__(self, z0: float, v: float, interval: int, t0: float = 0.0):
        super().__init__(interval)
        self.z0, self.v, self.t0 = z0, v, t0

    @classmethod
    def for_scene(cls, built) -> "WallReporter":
        """The driver of a built scene's moving wall.

        From its initial z, at walls.v, every walls.update_interval steps.

        Parameters
        ----------
        built : BuiltSystem
            The system; its scene must have walls.

        Returns
        -------
        WallReporter
            The driver (t0 = 0).
        """
        w = built.scene.walls
        return cls(built.wall_z0[1], w.v, w.update_interval)

    def attach(self, simulation) -> "WallReporter":
        """Set the first chunk's wall position and append this driver to the simulation's reporters.

        Parameters
        ----------
        simulation : openmm.app.Simulation
            The simulation.

        Returns
        -------
        WallReporter
            This driver.
        """
        self.apply(
            simulation.context, simulation.integrator.getStepSize(), simulation.context.getState().getTime()
        )
        simulation.reporters.append(self)
        return self

    def position(self, time: float) -> float:
        """z(t) = z0 + v (t - t0).

        Parameters
        ----------
        time : float
            Time, in tau.

        Returns
        -------
        float
            z of the moving wall, in sigma.
        """
        return self.z0 + self.v * (time - self.t0)

    def report(self, simulation, state):
        """OpenMM's reporter protocol.

        Parameters
        ----------
        simulation : openmm.app.Simulation
            The simulation (or the package's runner).
        state : openmm.State
            The state at this step, holding what :meth:`describeNextReport` asked for.
        """
        self.apply(simulation.context, simulation.integrator.getStepSize(), state.getTime())

    def apply(self, context: openmm.Context, dt, time) -> None:
        """Set ``wall_moving_z`` to its value at the middle of the chunk starting at ``time``.

        Parameters
        ----------
        context : openmm.Context
            The live context.
        dt : float or openmm.unit.Quantity
            The time step, in tau (ps) when a float.
        time : float or openmm.unit.Quantity
            The chunk's start time, in tau (ps) when a float.
        """
        dt = _ps(dt)
        context.setParameter("wall_moving_z", self.position(_ps(time) + 0.5 * self.interval * dt))


def _ps(value) -> float:
    """A time as a float in ps (= tau), whether it carries OpenMM units or not."""
    return value.value_in_unit(openmm.unit.picosecond) if hasattr(value, "value_in_unit") else float(value)


class PermanentSetReporter(Reporter):
    """Moves the rest angles of a permanent_set shell; an OpenMM reporter.

    Parameters
    ----------
    built : BuiltSystem
        The system; its scene has ``shell.plasticity = "permanent_set"``.
    interval : int, default PERMANENT_SET_INTERVAL
        Steps between updates.
    theta0 : ndarray, shape (n_angles,), optional
        Starting rest angles in radians (default: the built ones).

    Attributes
    ----------
    theta0 : ndarray, shape (n_angles,)
        The rest angles the Context holds, in radians.
    n_updates : int
        Updates that changed something.
    n_set : int
        Angle updates in all.

    Raises
    ------
    ValueError
        If the shell's plasticity is not "permanent_set".
    """

    include = ("positions",)

    def __init__(self, built, interval: int = PERMANENT_SET_INTERVAL, theta0: np.ndarray | None = None):
        shell = built.scene.shell
        if shell.plasticity != "permanent_set":
            raise ValueError(f"shell.plasticity is {shell.plasticity!r}, not 'permanent_set'")
        super().__init__(interval)
        self.triples = built.lattice.angles
        self.yield_angle = float(np.deg2rad(shell.yield_angle))
        _, self.force = bend_force(built.system)
        self.theta0 = np.array(built.rest_angles if theta0 is None else theta0, dtype=float)
        self.n_updates = 0
        self.n_set = 0

    def report(self, simulation, state):
        """OpenMM's reporter protocol.

        Parameters
        ----------
        simulation : openmm.app.Simulation
            The simulation (or the package's runner).
        state : openmm.State
            The state at this step, holding what :meth:`describeNextReport` asked for.
        """
        self.update(simulation.context, state.getPositions(asNumpy=True)._value)

    def update(self, context: openmm.Context, positions: np.ndarray) -> int:
        """Apply the set at ``positions``; return how many angles moved.

        Parameters
        ----------
        context : openmm.Context
            The live context; the changed rest angles are pushed into it.
        positions : ndarray, shape (n_beads, 3)
            Bead positions in sigma.

        Returns
        -------
        int
            The number of rest angles that moved.
        """
        theta = angles_of(np.asarray(positions, dtype=float), self.triples)
        new = permanent_set(theta, self.theta0, self.yield_angle)
        changed = np.flatnonzero(new != self.theta0)
        if changed.size:
            self._push(context, new, changed)
            self.n_updates += 1
            self.n_set += int(changed.size)
        return int(changed.size)

    def set_rest_angles(self, context: openmm.Context | None, theta0: np.ndarray) -> None:
        """Replace every rest angle, in the force and in ``context``.

        Parameters
        ----------
        context : openmm.Context or None
            The live context, or None to change the force only.
        theta0 : ndarray, shape (n_angles,)
            The rest angles, in radians.

        Raises
        ------
        ValueError
            If ``theta0`` has the wrong shape.
        """
        theta0 = np.asarray(theta0, dtype=float)
        if theta0.shape != self.theta0.shape:
            raise ValueError(f"expected {self.theta0.shape[0]} rest angles, got shape {theta0.shape}")
        self._push(context, theta0, np.arange(theta0.size))

    def _push(self, context, new: np.ndarray, changed: np.ndarray) -> None:
        set_bend_rest_angles(self.force, self.triples, new, changed)
        if context is not None:
            self.force.updateParametersInContext(context)
        self.theta0 = new.copy()

    # A companion of the CheckpointReporter: the set rest angles are not part of an OpenMM checkpoint
    def save_beside(self, checkpoint: Path, step: int) -> None:
        """Write the rest angles of ``step`` beside ``checkpoint`` (before the checkpoint itself).

        Parameters
        ----------
        checkpoint : Path
            The checkpoint's path; the rest angles go to REST_ANGLES_FILE in its folder.
        step : int
            The checkpoint's step.
        """
        save_rest_angles(Path(checkpoint).with_name(REST_ANGLES_FILE), step, self.theta0)

    def load_beside(self, checkpoint: Path, context: openmm.Context) -> None:
        """Load the rest angles of the step ``context`` was restored to from beside ``checkpoint``.

        Parameters
        ----------
        checkpoint : Path
            The checkpoint's path.
        context : openmm.Context
            The context, restored from the checkpoint; its rest angles are replaced.
        """
        rest = load_rest_angles(Path(checkpoint).with_name(REST_ANGLES_FILE), context.getStepCount())
        self.set_rest_angles(context, rest)
