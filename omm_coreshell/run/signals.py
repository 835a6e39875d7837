"""Signals as interrupts: SIGTERM and SIGHUP stop a run as Ctrl-C (SIGINT) does.

A batch scheduler pre-empts a job with SIGTERM (Slurm, PBS, Kubernetes, ``docker stop``), a closed
terminal sends SIGHUP.  While :func:`signals_as_interrupts` is active each of SIGINT, SIGTERM and
SIGHUP raises :class:`Interrupted` (a ``KeyboardInterrupt``) in the main thread, so that the runner's
Ctrl-C path (checkpoint where every row and frame due is on disk, status ``interrupted``) handles all
three, and the command exits with 128 + the signal's number, as a shell reports a process stopped by
that signal: 130 (SIGINT), 143 (SIGTERM), 129 (SIGHUP).

Once the first signal is raised, the run is stopping: a further signal is recorded, not raised,
until the outermost :func:`signals_as_interrupts` exits, so that it cannot cut the clean-up (the
checkpoint, status.json) short; the first signal's exit status stands.  (SIGKILL still ends the
process at once; the atomic writes keep the last checkpoint whole.)

Both are no-ops outside the main thread (Python delivers signals to the main thread only; a Dask
worker's thread keeps its process's handlers).
"""

from __future__ import annotations

import signal
import threading
from contextlib import contextmanager

__all__ = ["Interrupted", "SIGNALS", "signals_as_interrupts", "exit_status"]

#: The signals that stop a run cleanly.
SIGNALS = tuple(getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, name))

_state = {"stopping": False, "held": [], "depth": 0}


class Interrupted(KeyboardInterrupt):
    """A run stopped by a signal (SIGINT, SIGTERM or SIGHUP).

    Parameters
    ----------
    signum : int
        The signal's number.

    Attributes
    ----------
    signum : int
        The signal's number.
    name : str
        Its name ("SIGTERM").
    exit_status : int
        128 + signum, the shell's convention for a process stopped by a signal.
    """

    def __init__(self, signum: int):
        self.signum = int(signum)
        self.name = signal.Signals(self.signum).name
        self.exit_status = 128 + self.signum
        super().__init__(f"stopped by {self.name}")


def exit_status(exc: BaseException) -> int:
    """The exit status of a stop by ``exc``: 128 + its signal (130 for a plain KeyboardInterrupt).

    Parameters
    ----------
    exc : BaseException
        A KeyboardInterrupt (an :class:`Interrupted` carries its signal).

    Returns
    -------
    int
        The exit status.
    """
    return getattr(exc, "exit_status", 128 + signal.SIGINT)


def _handler(signum, frame):
    if _state["stopping"]:
        _state["held"].append(signum)  # recorded; the clean-up in progress is not cut short
        return
    _state["stopping"] = True
    raise Interrupted(signum)


def _main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


@contextmanager
def signals_as_interrupts(after=None):
    """While active (in the main thread), SIGINT, SIGTERM and SIGHUP raise :class:`Interrupted`.

    From the first signal on, further ones are held (not raised) until the outermost such context
    exits; the handlers that were there before are then put back, or ``after`` (``signal.SIG_IGN``:
    a command line that has done its work and only reports and exits).  Nested uses are fine.
    """
    if not _main_thread():
        yield
        return
    before = {s: signal.getsignal(s) for s in SIGNALS}
    _state["depth"] += 1
    try:
        for s in SIGNALS:
            signal.signal(s, _handler)
        yield
    finally:
        _state["depth"] -= 1
        if not _state["depth"]:  # the outermost: the stop is over
            for s, h in before.items():
                signal.signal(s, after if after is not None else h if h is not None else signal.SIG_DFL)
            _state["stopping"] = False
            _state["held"].clear()
