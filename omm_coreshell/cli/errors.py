"""The error ladder of the command line: failures into messages and exit codes."""

from __future__ import annotations

import sys
import warnings

__all__ = ["guarded", "EX_TEMPFAIL"]

#: The exit code of a run stopped at its time limit (--max-hours), checkpointed: sysexits.h's
#: EX_TEMPFAIL, "try again later" (resume it).
EX_TEMPFAIL = 75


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
        reached, checkpointed, 130 Ctrl-C (``resume`` is the command that continues).
    """
    from ..model.scene import SceneError
    from ..run.folder import RunFolderError
    from ..run.restart import PortableResumeWarning, TimeLimitReached
    from ..run.runner import RunArgumentError
    from ..run.sampling import SimulationBlowup

    shown = warnings.showwarning

    def show(message, category, *rest, **kw):
        if issubclass(category, PortableResumeWarning):  # a resume on other hardware, said plainly
            print(f"{name}: note: {message}", file=sys.stderr)
        else:
            shown(message, category, *rest, **kw)

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("always", PortableResumeWarning)
            warnings.showwarning = show
            action()
    except (SceneError, RunFolderError, RunArgumentError, *bad_input) as exc:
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
    except KeyboardInterrupt:
        print(f"\n{name}: interrupted; continue with: {resume}", file=sys.stderr)
        return 130
    return 0
