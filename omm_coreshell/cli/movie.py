"""``omm-coreshell movie``."""

from __future__ import annotations

import sys
from pathlib import Path

from ..analysis.movie import make_movie
from .options import at_most, count


def add_arguments(p) -> None:
    """The ``omm-coreshell movie`` arguments.

    Parameters
    ----------
    p : argparse.ArgumentParser
        The subcommand's parser; the arguments are added to it.
    """
    p.add_argument("run_dir", metavar="DIR", help="a run folder")
    p.add_argument("--out", help="file to write (default DIR/compression.gif or .mp4)")
    p.add_argument(
        "--format",
        choices=("auto", "gif", "mp4"),
        default="auto",
        help="gif (Pillow, always there), mp4 (needs ffmpeg), auto: mp4 if ffmpeg exists (default)",
    )
    p.add_argument("--every", type=count, default=1, help="use every n-th trajectory frame (default 1)")
    p.add_argument("--fps", type=at_most(1000), default=8, help="frames per second (default 8)")
    p.add_argument("--dpi", type=at_most(2400), default=80, help="resolution (default 80)")
    p.add_argument("--no-modes", action="store_true", help="do not classify frames for the titles")


def main(args) -> int:
    """``omm-coreshell movie DIR``: render the compression (:func:`~omm_coreshell.analysis.movie.make_movie`).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed arguments (:func:`add_arguments`).

    Returns
    -------
    int
        The exit status: 0 on success; 2 when DIR is no run folder, MP4 is asked for without ffmpeg, or the
        trajectory is empty.
    """
    run_dir = Path(args.run_dir)
    from ..run.folder import not_a_run_folder

    problem = not_a_run_folder(run_dir)
    if problem:
        print(f"omm-coreshell movie: {problem}", file=sys.stderr)
        return 2
    try:
        out = make_movie(
            run_dir,
            args.out,
            every=max(args.every, 1),
            fps=args.fps,
            fmt=args.format,
            dpi=args.dpi,
            progress=not args.quiet,
            label_modes=not args.no_modes,
        )
    except RuntimeError as exc:
        print(f"omm-coreshell movie: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {out}")
    return 0
