"""``omm-coreshell run SCENE --out DIR``."""

from __future__ import annotations

import sys

from .errors import guarded
from .options import count, positive


def add_arguments(r) -> None:
    """The ``omm-coreshell run`` arguments.

    Parameters
    ----------
    r : argparse.ArgumentParser
        The subcommand's parser; the arguments are added to it.
    """
    r.add_argument(
        "scene",
        nargs="?",
        help="scene file (TOML), or the name of a shipped scene (omm-coreshell scenes lists them); "
        "optional with --resume, which then uses the run folder's own scene.toml",
    )
    r.add_argument("--out", required=True, help="run folder to write (created if absent)")
    r.add_argument(
        "--steps", type=count, help="total number of steps of the run (default: until walls.target)"
    )
    r.add_argument(
        "--platform",
        help="OpenMM platform by name: Reference, CPU, CUDA or OpenCL (default: the scene's run.platform)",
    )
    r.add_argument(
        "--resume",
        action="store_true",
        help="continue the run in --out from its last checkpoint; rows and frames written after "
        "the checkpoint are dropped and written again",
    )
    r.add_argument("--overwrite", action="store_true", help="replace a run that --out already holds")
    r.add_argument(
        "--max-hours",
        type=positive,
        metavar="H",
        help="stop cleanly before H hours (a batch job's limit): at the first report step past H the "
        "run checkpoints, status.json says 'interrupted' and the command exits with 75 (EX_TEMPFAIL); "
        "--resume goes on",
    )
    r.add_argument(
        "--allow-huge",
        action="store_true",
        help="run even with more than 1e12 steps, or a shell larger than the memory available here "
        "(both refused by default, with the estimate)",
    )


def main(args) -> int:
    """``omm-coreshell run SCENE --out DIR``: run (or resume) the scene into the run folder.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed arguments (:func:`add_arguments`).

    Returns
    -------
    int
        The exit status: 0 on success, 2 on bad input (no SCENE without --resume, an invalid scene, a run
        folder that cannot be used, a missing platform, a run too large), 3 on a blow-up, 75 at the time limit
        (--max-hours, checkpointed), 130, 143 or 129 on SIGINT, SIGTERM or SIGHUP, checkpointed
        (:func:`~omm_coreshell.cli.errors.guarded`).
    """
    from ..model.scene import load_scene
    from ..run.runner import Run

    if args.scene is None and not args.resume:
        print("omm-coreshell run: a SCENE is required unless --resume is given", file=sys.stderr)
        return 2

    def action():
        scene = load_scene(args.scene) if args.scene else None
        out = Run(
            scene,
            args.out,
            resume=args.resume,
            overwrite=args.overwrite,
            steps=args.steps,
            platform=args.platform,
            progress=not args.quiet,
            max_hours=args.max_hours,
            allow_huge=args.allow_huge,
        ).run()
        print(f"finished: {out}")

    return guarded("omm-coreshell run", args.out, f"omm-coreshell run --out {args.out} --resume", action)
