"""Reporters in OpenMM's protocol (``describeNextReport`` / ``report``) that write what a run
keeps and shows.

- :class:`CSVReporter` writes ``report.csv``: one row per report, its columns
  driven by the single list :data:`~omm_coreshell.run.sampling.COLUMNS` of (name, unit, getter).
- :class:`CheckpointReporter` writes an OpenMM checkpoint atomically (temp file,
  then rename), so a run killed at any moment keeps its last good one.
- :class:`ProgressReporter` shows steps, L/L0 and the time left.

Each works with ``openmm.app.Simulation`` as well as with the package's runner,
has ``close()`` and is a context manager.  DCD trajectories use OpenMM's own
``DCDReporter``.  The reporters that change the Context (the moving wall, the permanent set)
are in run/drivers.py; what a report reads and the blow-up check in run/sampling.py.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import openmm

from ..model.forces import BuiltSystem
from .folder import atomic_write
from .integrity import write_checksums
from .sampling import COLUMNS, BlowupCheck, sample

__all__ = [
    "Reporter",
    "CSVReporter",
    "CheckpointReporter",
    "ProgressReporter",
]


class Reporter:
    """The base of the package's reporters and drivers: OpenMM's reporter protocol every
    ``interval`` steps.

    A subclass sets :attr:`include` (what the State handed to :meth:`report` must hold) and
    implements :meth:`report`; :meth:`close` releases what it holds (nothing here).  Every reporter
    is a context manager.

    Parameters
    ----------
    interval : int
        Steps between reports; a report falls on every multiple of it.
    """

    #: What the State must hold: any of "positions", "velocities", "forces", "energy".
    include: tuple = ()

    def __init__(self, interval: int):
        self.interval = int(interval)

    def _steps(self, simulation) -> int:
        """Steps from the simulation's current step to the next multiple of the interval."""
        return self.interval - simulation.currentStep % self.interval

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
        return {"steps": self._steps(simulation), "periodic": False, "include": list(self.include)}

    def report(self, simulation, state) -> None:
        """OpenMM's reporter protocol: act at a report step (a subclass says how).

        Parameters
        ----------
        simulation : openmm.app.Simulation
            The simulation (or the package's runner).
        state : openmm.State
            The state at this step, holding what :attr:`include` names.
        """
        raise NotImplementedError

    def close(self) -> None:
        """Release what the reporter holds (nothing here)."""

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class CSVReporter(Reporter):
    """report.csv: a header line, then one row of ``columns`` (default :data:`COLUMNS`) per report.

    With ``append`` an existing file is continued (no new header).  Each row is checked by a
    :class:`~omm_coreshell.run.sampling.BlowupCheck` (the absolute bounds, from the first row on)
    before it is written, and flushed.  The State always holds the
    velocities: the check reads them (the displacement per step), and so may the columns.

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
    """

    #: The State holds the velocities (the blow-up check reads them).
    velocities = True
    include = ("positions", "velocities", "energy")

    def __init__(
        self,
        path: str | Path,
        built: BuiltSystem,
        interval: int,
        append: bool = False,
        columns: list | None = None,
    ):
        super().__init__(interval)
        self.built = built
        self.path = Path(path)
        self.columns = COLUMNS if columns is None else columns
        self.names = [c[0] for c in self.columns]
        self.check = BlowupCheck(built)
        new = not (append and self.path.exists() and self.path.stat().st_size > 0)
        self._fh = open(self.path, "w" if new else "a")
        if new:
            self._fh.write(",".join(self.names) + "\n")
            self._fh.flush()
        self.last: dict | None = None

    def report(self, simulation, state):
        """OpenMM's reporter protocol.

        Parameters
        ----------
        simulation : openmm.app.Simulation
            The simulation (or the package's runner).
        state : openmm.State
            The state at this step, holding what :meth:`describeNextReport` asked for.
        """
        s = sample(simulation.context, self.built, state, simulation.currentStep, velocities=True)
        row = {name: get(s, self.built) for name, _, get in self.columns}
        self.check.check(s)
        self._fh.write(",".join(_fmt(row[name]) for name in self.names) + "\n")
        self._fh.flush()
        self.last = row

    def guard(self, context: openmm.Context) -> None:
        """Check the live state against the blow-up bounds, writing nothing (before a checkpoint).

        Parameters
        ----------
        context : openmm.Context
            The live context.

        Raises
        ------
        SimulationBlowup
            If a bound is broken (:class:`~omm_coreshell.run.sampling.BlowupCheck`).
        """
        state = context.getState(getPositions=True, getVelocities=True, getEnergy=True)
        self.check.check(sample(context, self.built, state, context.getStepCount(), velocities=True))

    def close(self):
        """Close report.csv."""
        if not self._fh.closed:
            self._fh.close()


def _fmt(value) -> str:
    return str(value) if isinstance(value, (int, np.integer)) else repr(float(value))


class CheckpointReporter(Reporter):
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
    guard : callable, optional
        ``guard(context)``, called before each periodic checkpoint; it raises (a blow-up) to keep
        the last good checkpoint instead (the runner's is :meth:`CSVReporter.guard`).
    """

    def __init__(self, path: str | Path, interval: int, on_save=None, companions=(), guard=None):
        super().__init__(interval)
        self.path = Path(path)
        self.on_save = on_save
        self.companions = list(companions)
        self.guard = guard

    def report(self, simulation, state):
        """OpenMM's reporter protocol.

        Parameters
        ----------
        simulation : openmm.app.Simulation
            The simulation (or the package's runner).
        state : openmm.State
            The state at this step, holding what :meth:`describeNextReport` asked for.
        """
        if self.guard is not None:
            self.guard(simulation.context)
        self.save(simulation.context)

    def save(self, context: openmm.Context) -> None:
        """Write the checkpoint now: the companions first, then the checksums of the checkpoint and
        of state.xml (:func:`~.integrity.write_checksums`), then the checkpoint, each atomically.

        Parameters
        ----------
        context : openmm.Context
            The live context.
        """
        step = context.getStepCount()
        for companion in self.companions:
            companion.save_beside(self.path, step)
        data = context.createCheckpoint()
        write_checksums(self.path, data)  # before the checkpoint: a resume tells a cut write from a whole one
        atomic_write(self.path, data)
        if self.on_save is not None:
            self.on_save(step)


class ProgressReporter(Reporter):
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
