"""The error ladder of the command line: failures into messages and exit codes."""

from __future__ import annotations

import errno
import sys
import warnings

__all__ = ["guarded", "expected", "describe", "EX_TEMPFAIL", "EX_SOFTWARE"]

#: The exit code of a run stopped at its time limit (--max-hours), checkpointed: sysexits.h's
#: EX_TEMPFAIL, "try again later" (resume it).
EX_TEMPFAIL = 75
#: The exit code of an unexpected error (a bug): sysexits.h's EX_SOFTWARE.
EX_SOFTWARE = 70


def expected(exc: BaseException) -> bool:
    """Whether ``exc`` is an expected failure (bad input: exit status 2), not a bug.

    Bad input is a bad scene, sweep or release (their errors are ValueErrors), a run folder that
    cannot be used, an unusable argument, a file that cannot be read or written (OSError: absent,
    a folder, no permission, the disk full) or decoded, and OpenMM's refusal of a platform.

    Parameters
    ----------
    exc : BaseException
        The failure.

    Returns
    -------
    bool
        True for bad input.
    """
    from ..run.folder import RunFolderError

    return isinstance(exc, (ValueError, OSError, RunFolderError, EOFError)) or (
        type(exc) is RuntimeError  # get_platform's "not available here"
    )


def describe(exc: BaseException) -> str:
    """The one-line message of an expected failure, naming the file where the error has one.

    Parameters
    ----------
    exc : BaseException
        The failure.

    Returns
    -------
    str
        The message.
    """
    if isinstance(exc, OSError) and exc.strerror:
        where = f"{exc.filename}: " if exc.filename else ""
        full = " (the disk is full)" if exc.errno == errno.ENOSPC else ""
        return f"{where}{exc.strerror}{full}"
    if isinstance(exc, UnicodeDecodeError):
        return f"a file is not UTF-8 text ({exc.reason} at byte {exc.start})"
    return str(exc) or type(exc).__name__


def guarded(name: str, out, resume: str, action, bad_input: tuple = ()) -> int:
    """Run ``action()`` for the subcommand ``name`` and turn its failures into messages and exit codes.

    A PortableResumeWarning (a resume on other hardware) is printed as a plain note on stderr.

    Parameters
    ----------
    name : str
        The subcommand, the prefix of every message.
    out : str or Path
        The run folder (named in the blow-up message).
    resume : str
        The command that continues the run (named after a stop).
    action : callable
        ``action()``, run with no arguments.
    bad_input : tuple of type, default ()
        More exception types that mean bad input.

    Returns
    -------
    int
        The exit status: 0 on success, 2 bad input (a scene, a run folder, a platform, a step count),
        3 a blow-up (the last good checkpoint kept in ``out``), 75 the time limit (--max-hours)
        reached, checkpointed, 128 + the signal on SIGINT (130), SIGTERM (143) or SIGHUP (129), checkpointed
        (``resume`` is the command that continues).
    """
    from ..model.scene import SceneError
    from ..run.estimate import ResourceError
    from ..run.folder import FolderRepaired, RunFolderError
    from ..run.restart import PortableResumeWarning, TimeLimitReached
    from ..run.runner import RunArgumentError
    from ..run.sampling import SimulationBlowup
    from ..run.signals import exit_status

    shown = warnings.showwarning

    def show(message, category, *rest, **kw):
        if issubclass(category, (PortableResumeWarning, FolderRepaired)):  # said plainly, as a note
            print(f"{name}: note: {message}", file=sys.stderr)
        else:
            shown(message, category, *rest, **kw)

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("always", PortableResumeWarning)
            warnings.simplefilter("always", FolderRepaired)
            warnings.showwarning = show
            action()
    except (SceneError, RunFolderError, RunArgumentError, ResourceError, *bad_input) as exc:
        print(f"{name}: {exc}", file=sys.stderr)
        return 2
    except SimulationBlowup as exc:
        print(f"{name}: {exc}\nThe last good checkpoint is kept in {out}.", file=sys.stderr)
        return 3
    except RuntimeError as exc:  # e.g. a platform that is not there
        print(f"{name}: {exc}", file=sys.stderr)
        return 2
    except TimeLimitReached as exc:
        print(f"{name}: {exc}\nContinue with: {resume}", file=sys.stderr)
        return EX_TEMPFAIL
    except KeyboardInterrupt as exc:  # Ctrl-C, SIGTERM or SIGHUP (run/signals.py)
        print(f"\n{name}: {exc or 'stopped by SIGINT'}; continue with: {resume}", file=sys.stderr)
        return exit_status(exc)
    return 0
