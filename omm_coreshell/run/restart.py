"""The portable restart: ``state.xml`` beside ``checkpoint.chk``, and a resume on other hardware.

An OpenMM checkpoint is exact (it holds the thermostat's random state) but platform specific: a
CPU checkpoint does not load on Reference or CUDA, nor always on another machine or OpenMM build.
So with every checkpoint the runner also writes ``state.xml``: ``openmm.XmlSerializer`` of
``context.getState(positions, velocities, parameters, integratorParameters)`` at the same step
(:class:`StateCompanion`, a companion of the :class:`~.reporters.CheckpointReporter`, written
atomically: temporary file, then rename).

A resume (:func:`restore`) loads ``checkpoint.chk`` when it can; when the platform asked for is not
the run's, or the checkpoint does not load here (``OpenMMException``), it continues from
``state.xml`` (``Context.setState``, then the step count of the state).  Such a resume is not
bitwise identical to an uninterrupted run: another platform's arithmetic differs in the last bits,
and with OpenMM's LangevinMiddleIntegrator the thermostat's random stream restarts (the compiled
ShellIntegrator's noise depends on the seed and the step, so it goes on).  It says so (a
:class:`PortableResumeWarning`, and the run's status.json).

A run with a time limit (``max_hours``, a batch job's) stops cleanly before it:
:class:`TimeLimitReporter` looks at the clock at each report step and raises
:class:`TimeLimitReached`, which the runner catches, checkpoints and records as ``interrupted``;
the overshoot is at most one report interval.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import openmm

from ..model import plugin
from .folder import RunFolderError, atomic_write
from .integrity import checksum_problem
from .reporters import Reporter

__all__ = [
    "STATE_FILE",
    "PortableResumeWarning",
    "StateCompanion",
    "Restored",
    "load_state",
    "restore",
    "TimeLimitReached",
    "TimeLimitReporter",
]

#: The portable restart beside checkpoint.chk.
STATE_FILE = "state.xml"


class PortableResumeWarning(UserWarning):
    """A run resumed from state.xml (another platform or machine): not bitwise identical to an
    uninterrupted run."""


class StateCompanion:
    """Writes ``state.xml`` beside each checkpoint: the state of ``context`` at that step.

    ``save_beside`` is the CheckpointReporter's companion hook, called before the checkpoint itself.

    Parameters
    ----------
    context : openmm.Context
        The run's live context.
    """

    def __init__(self, context: openmm.Context):
        self.context = context

    def save_beside(self, checkpoint: Path, step: int) -> None:
        """Write state.xml (positions, velocities, parameters, integrator parameters) atomically.

        Parameters
        ----------
        checkpoint : Path
            The checkpoint's path; state.xml goes beside it.
        step : int
            The checkpoint's step (the state holds its own step count).
        """
        state = self.context.getState(
            positions=True, velocities=True, parameters=True, integratorParameters=True
        )
        atomic_write(Path(checkpoint).with_name(STATE_FILE), openmm.XmlSerializer.serialize(state))


def load_state(path: str | Path) -> openmm.State:
    """The openmm.State of a state.xml.

    Parameters
    ----------
    path : str or Path
        The state.xml.

    Returns
    -------
    openmm.State
        The deserialized state.
    """
    return openmm.XmlSerializer.deserialize(Path(path).read_text())


@dataclass
class Restored:
    """How a resume restored its Context.

    Parameters
    ----------
    source : str
        "checkpoint" or "state.xml".
    step : int
        The step restored.
    reason : str, default ""
        For state.xml: why the checkpoint was not used.
    note : str, default ""
        For state.xml: the sentence a user is told.
    """

    source: str
    step: int
    reason: str = ""
    note: str = ""


def restore(
    context: openmm.Context, folder: str | Path, ran_on: str, platform: str, switched: bool
) -> Restored:
    """Restore ``context`` from the run folder ``folder``: from checkpoint.chk, else from state.xml.

    From checkpoint.chk unless ``switched`` (the platform asked for, ``platform``, is not the run's,
    ``ran_on``), the checkpoint does not match its checksum (checkpoint.sha256: damaged, or a kill cut
    its write short), or it does not load here; then from state.xml, with a
    :class:`PortableResumeWarning` that says why.

    Parameters
    ----------
    context : openmm.Context
        The new context to restore.
    folder : str or Path
        The run folder (checkpoint.chk, state.xml).
    ran_on : str
        The platform the run ran on.
    platform : str
        The platform of ``context``.
    switched : bool
        Whether ``platform`` is not the run's (then the checkpoint is not tried).

    Returns
    -------
    Restored
        Where the state came from and its step.

    Raises
    ------
    FileNotFoundError
        When state.xml is needed and absent (a RunFolderError's message is the caller's).
    RunFolderError
        When state.xml is needed and does not match its checksum or cannot be read.
    """
    folder = Path(folder)
    if switched:
        reason = (
            f"the run ran on {ran_on} and this resume asks for {platform}; checkpoints are platform specific"
        )
    elif checksum_problem(folder / "checkpoint.chk"):
        reason = checksum_problem(folder / "checkpoint.chk")
    else:
        try:
            context.loadCheckpoint((folder / "checkpoint.chk").read_bytes())
            return Restored("checkpoint", context.getStepCount())
        except openmm.OpenMMException as exc:
            reason = (
                f"checkpoint.chk does not load on {platform} here ({str(exc).splitlines()[0]}): "
                "it was written on another platform, machine or OpenMM build"
            )
    path = folder / STATE_FILE
    if not path.exists():
        raise FileNotFoundError(
            f"{folder}: {reason}, and the folder has no {STATE_FILE} to continue from (runs written "
            f"before omm_coreshell 0.2.0 lack it); resume on {ran_on}"
        )
    damaged = checksum_problem(path)
    try:
        if damaged:
            raise ValueError(damaged)
        state = load_state(path)
    except (ValueError, UnicodeDecodeError, openmm.OpenMMException) as exc:
        raise RunFolderError(
            f"{folder}: {reason}, and {STATE_FILE} cannot be used either ({str(exc).splitlines()[0]}); "
            "the run cannot continue: start it again with --overwrite"
        ) from None
    context.setState(state)
    step = int(state.getStepCount())
    context.setStepCount(step)
    if plugin.is_shell_integrator(context.getIntegrator()):
        why = (
            "the thermostat's noise, which depends on the step, goes on as it would have, but the "
            "arithmetic of another platform or build differs in its last bits"
        )
    else:
        why = "the thermostat's random stream restarts"
    note = (
        f"resumed at step {step} on {platform} from {STATE_FILE} ({reason}): this run is not bitwise "
        f"identical to an uninterrupted one ({why})"
    )
    warnings.warn(note, PortableResumeWarning, stacklevel=3)
    return Restored(STATE_FILE, step, reason, note)


class TimeLimitReached(Exception):
    """A run stopped at its time limit (``max_hours``), checkpointed: resume it to go on.

    Parameters
    ----------
    step : int
        The step it stopped at.
    max_hours : float
        The time limit, in hours.
    message : str, default ""
        The message; default "stopped at step ...: the time limit of ... h was reached".
    """

    def __init__(self, step: int, max_hours: float, message: str = ""):
        self.step, self.max_hours = step, max_hours
        super().__init__(message or f"stopped at step {step}: the time limit of {max_hours:g} h was reached")


class TimeLimitReporter(Reporter):
    """An OpenMM reporter that raises :class:`TimeLimitReached` once ``deadline`` has passed.

    It raises at the first of its steps (every ``interval``) at which ``deadline`` (``time.time()``,
    seconds) has passed.  Listed last, so that every row, frame and checkpoint due at that step is
    written first.

    Parameters
    ----------
    deadline : float
        ``time.time()`` of the limit, in seconds.
    interval : int
        Steps between looks at the clock.
    max_hours : float
        The limit in hours, for the message.
    """

    def __init__(self, deadline: float, interval: int, max_hours: float):
        super().__init__(interval)
        self.deadline, self.max_hours = float(deadline), float(max_hours)

    def report(self, simulation, state):
        """OpenMM's reporter protocol: raise :class:`TimeLimitReached` once the deadline has passed.

        Parameters
        ----------
        simulation : openmm.app.Simulation
            The simulation (or the package's runner).
        state : openmm.State
            The state at this step (unused).
        """
        if time.time() >= self.deadline:
            raise TimeLimitReached(simulation.currentStep, self.max_hours)
