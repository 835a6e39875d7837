"""Reporters in OpenMM's protocol (``describeNextReport`` / ``report``).

- :class:`CSVReporter` writes ``report.csv``: one row per report, its columns
  driven by the single list :data:`COLUMNS` of (name, unit, getter).
- :class:`CheckpointReporter` writes an OpenMM checkpoint atomically (temp file,
  then rename), so a run killed at any moment keeps its last good one.
- :class:`ProgressReporter` shows steps, L/L0 and the time left.
- :class:`WallReporter` moves the wall at constant velocity (``wall_moving_z``).
- :class:`PermanentSetReporter` moves the rest angles of a ``permanent_set`` shell
  (model/plasticity.py has the rule).

Each works with ``openmm.app.Simulation`` as well as with the package's runner,
has ``close()`` and is a context manager.  DCD trajectories use OpenMM's own
``DCDReporter``.

Energy components are read once per report, one ``getState`` per force group
(each evaluates that group only), never every step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import openmm

from ..model.forces import BuiltSystem
from ..model.lattice import angles_of
from ..model.plasticity import PERMANENT_SET_INTERVAL, bend_force, permanent_set, set_bend_rest_angles
from .folder import REST_ANGLES_FILE, atomic_write, load_rest_angles, save_rest_angles

__all__ = [
    "Sample",
    "sample",
    "COLUMNS",
    "CSVReporter",
    "CheckpointReporter",
    "ProgressReporter",
    "WallReporter",
    "PermanentSetReporter",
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
COLUMN_NAMES = [c[0] for c in COLUMNS]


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


class _Reporter:
    def __init__(self, interval: int):
        self.interval = int(interval)

    def _steps(self, simulation) -> int:
        return self.interval - simulation.currentStep % self.interval

    def close(self) -> None:
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class CSVReporter(_Reporter):
    """report.csv: a header line, then one row of ``columns`` (default :data:`COLUMNS`) per report.

    With ``append`` an existing file is continued (no new header).  Each row is checked by an
    :class:`EnergyBudget` before it is written, and flushed.

    Parameters
    ----------
    path : str or Path
        report.csv.
    built : BuiltSystem
        The system the getters read.
    interval : int
        Steps between rows.
    append : bool, default False
        Continue an existing, non-empty file.
    columns : list, optional
        (name, unit, getter(sample, built)) per column; default :data:`COLUMNS`.
    velocities : bool, default False
        The columns read ``Sample.velocities`` (the State then holds them).
    """

    def __init__(
        self,
        path: str | Path,
        built: BuiltSystem,
        interval: int,
        append: bool = False,
        columns: list | None = None,
        velocities: bool = False,
    ):
        super().__init__(interval)
        self.built = built
        self.path = Path(path)
        self.columns = COLUMNS if columns is None else columns
        self.names = [c[0] for c in self.columns]
        self.velocities = velocities
        self.budget = EnergyBudget(built)
        new = not (append and self.path.exists() and self.path.stat().st_size > 0)
        self._fh = open(self.path, "w" if new else "a")
        if new:
            self._fh.write(",".join(self.names) + "\n")
            self._fh.flush()
        self.last: dict | None = None

    def describeNextReport(self, simulation):
        """OpenMM's reporter protocol.

        Parameters
        ----------
        simulation : openmm.app.Simulation
            The simulation (or the package's runner), for its current step.

        Returns
        -------
        dict
            Steps to the next report and what the State must hold.
        """
        include = ["positions", "energy"] + (["velocities"] if self.velocities else [])
        return {"steps": self._steps(simulation), "periodic": False, "include": include}

    def report(self, simulation, state):
        """OpenMM's reporter protocol.

        Parameters
        ----------
        simulation : openmm.app.Simulation
            The simulation (or the package's runner).
        state : openmm.State
            The state at this step, holding what :meth:`describeNextReport` asked for.
        """
        s = sample(simulation.context, self.built, state, simulation.currentStep, self.velocities)
        row = {name: get(s, self.built) for name, _, get in self.columns}
        self.budget.check(s, row)
        self._fh.write(",".join(_fmt(row[name]) for name in self.names) + "\n")
        self._fh.flush()
        self.last = row

    def close(self):
        """Close report.csv."""
        if not self._fh.closed:
            self._fh.close()


def _fmt(value) -> str:
    return str(value) if isinstance(value, (int, np.integer)) else repr(float(value))


class CheckpointReporter(_Reporter):
    """Writes ``context.createCheckpoint()`` to ``path`` every ``interval`` steps, atomically.

    A run killed mid-write keeps the previous checkpoint whole.

    The checkpoint holds positions, velocities, time, step count, every context
    parameter (the wall position included) and the thermostat's random state,
    so a resumed run continues exactly on the same platform.  ``on_save(step)``, if given, is
    called after each checkpoint is on disk (the runner records it in status.json).  Each of
    ``companions`` (state the checkpoint lacks, such as the permanent set's rest angles) has
    ``save_beside(checkpoint_path, step)``, called before the checkpoint is written, so that a
    checkpoint on disk always has its companions.

    Parameters
    ----------
    path : str or Path
        The checkpoint file (checkpoint.chk).
    interval : int
        Steps between checkpoints.
    on_save : callable, optional
        ``on_save(step)``, called after each checkpoint is on disk.
    companions : iterable, default ()
        Objects with ``save_beside(checkpoint_path, step)``.
    """

    def __init__(self, path: str | Path, interval: int, on_save=None, companions=()):
        super().__init__(interval)
        self.path = Path(path)
        self.on_save = on_save
        self.companions = list(companions)

    def describeNextReport(self, simulation):
        """OpenMM's reporter protocol.

        Parameters
        ----------
        simulation : openmm.app.Simulation
            The simulation (or the package's runner), for its current step.

        Returns
        -------
        dict
            Steps to the next report and what the State must hold.
        """
        return {"steps": self._steps(simulation), "periodic": False, "include": []}

    def report(self, simulation, state):
        """OpenMM's reporter protocol.

        Parameters
        ----------
        simulation : openmm.app.Simulation
            The simulation (or the package's runner).
        state : openmm.State
            The state at this step, holding what :meth:`describeNextReport` asked for.
        """
        self.save(simulation.context)

    def save(self, context: openmm.Context) -> None:
        """Write the checkpoint now: the companions first, then the checkpoint, atomically.

        Parameters
        ----------
        context : openmm.Context
            The live context.
        """
        step = context.getStepCount()
        for companion in self.companions:
            companion.save_beside(self.path, step)
        atomic_write(self.path, context.createCheckpoint())
        if self.on_save is not None:
            self.on_save(step)


class ProgressReporter(_Reporter):
    """A tqdm progress bar over steps, with ``postfix(state) -> str`` beside it (L/L0, say).

    Parameters
    ----------
    total_steps : int
        The bar's total.
    interval : int
        Steps between updates.
    start_step : int, default 0
        The bar's start (a resumed run's step).
    enabled : bool, default True
        Show the bar.
    postfix : callable, optional
        ``postfix(state) -> str``, shown beside the bar.
    """

    def __init__(
        self, total_steps: int, interval: int, start_step: int = 0, enabled: bool = True, postfix=None
    ):
        super().__init__(interval)
        from tqdm.auto import tqdm

        self.postfix = postfix
        self._bar = tqdm(
            total=total_steps,
            initial=start_step,
            unit="step",
            disable=not enabled,
            dynamic_ncols=True,
            smoothing=0.1,
        )
        self._last = start_step

    def describeNextReport(self, simulation):
        """OpenMM's reporter protocol.

        Parameters
        ----------
        simulation : openmm.app.Simulation
            The simulation (or the package's runner), for its current step.

        Returns
        -------
        dict
            Steps to the next report and what the State must hold.
        """
        return {"steps": self._steps(simulation), "periodic": False, "include": []}

    def report(self, simulation, state):
        """OpenMM's reporter protocol.

        Parameters
        ----------
        simulation : openmm.app.Simulation
            The simulation (or the package's runner).
        state : openmm.State
            The state at this step, holding what :meth:`describeNextReport` asked for.
        """
        step = simulation.currentStep
        if self.postfix is not None:
            self._bar.set_postfix_str(self.postfix(state), refresh=False)
        self._bar.update(step - self._last)
        self._last = step

    def close(self):
        """Close the progress bar."""
        self._bar.close()


class WallReporter:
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
        self.z0, self.v, self.interval, self.t0 = z0, v, interval, t0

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

    def describeNextReport(self, simulation):
        """OpenMM's reporter protocol.

        Parameters
        ----------
        simulation : openmm.app.Simulation
            The simulation (or the package's runner), for its current step.

        Returns
        -------
        dict
            Steps to the next report and what the State must hold.
        """
        steps = self.interval - simulation.currentStep % self.interval
        return {"steps": steps, "periodic": False, "include": []}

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


class PermanentSetReporter:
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

    def __init__(self, built, interval: int = PERMANENT_SET_INTERVAL, theta0: np.ndarray | None = None):
        shell = built.scene.shell
        if shell.plasticity != "permanent_set":
            raise ValueError(f"shell.plasticity is {shell.plasticity!r}, not 'permanent_set'")
        self.interval = int(interval)
        self.triples = built.lattice.angles
        self.yield_angle = float(np.deg2rad(shell.yield_angle))
        _, self.force = bend_force(built.system)
        self.theta0 = np.array(built.rest_angles if theta0 is None else theta0, dtype=float)
        self.n_updates = 0
        self.n_set = 0

    # OpenMM's reporter protocol
    def describeNextReport(self, simulation):
        """OpenMM's reporter protocol.

        Parameters
        ----------
        simulation : openmm.app.Simulation
            The simulation (or the package's runner), for its current step.

        Returns
        -------
        dict
            Steps to the next report and what the State must hold.
        """
        steps = self.interval - simulation.currentStep % self.interval
        return {"steps": steps, "periodic": False, "include": ["positions"]}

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

    def close(self) -> None:
        """Nothing to close (for the reporters' common interface)."""
        pass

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
