"""The error ladder of the command line: failures into messages and exit codes."""

from __future__ import annotations

import sys

__all__ = ["guarded"]


def guarded(name: str, out, resume: str, action, bad_input: tuple = ()) -> int:
    """Run ``action()`` for the subcommand ``name`` and turn its failures into messages and exit
    codes: 2 bad input (a scene, a run folder, a platform, a step count), 3 a blow-up (the last good
    checkpoint kept in ``out``), 130 Ctrl-C (``resume`` is the command that continues)."""
    from ..model.scene import SceneError
    from ..run.folder import RunFolderError
    from ..run.reporters import SimulationBlowup
    from ..run.runner import RunArgumentError

    try:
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
    except KeyboardInterrupt:
        print(f"\n{name}: interrupted; continue with: {resume}", file=sys.stderr)
        return 130
    return 0
