"""``omm-coreshell export``."""

from __future__ import annotations

import sys
from pathlib import Path

from .options import count


def add_arguments(p) -> None:
    """The ``omm-coreshell export`` arguments.

    Parameters
    ----------
    p : argparse.ArgumentParser
        The subcommand's parser; the arguments are added to it.
    """
    p.add_argument("run_dir", metavar="RUN", help="a run folder")
    p.add_argument(
        "--format",
        choices=("xyz", "vtk", "gsd"),
        required=True,
        help="xyz: extended XYZ, one file (OVITO, ase); vtk: one .vtu surface per frame and a .pvd "
        "time series (ParaView; needs the viewers extra); gsd: HOOMD's GSD (OVITO; needs the viewers extra)",
    )
    p.add_argument("--every", type=count, default=1, help="export every K-th trajectory frame (default 1)")
    p.add_argument("--out", help="folder to write into (default RUN/export)")


def main(args) -> int:
    """``omm-coreshell export RUN --format FMT``: write the shell per frame for a viewer.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed arguments (:func:`add_arguments`).

    Returns
    -------
    int
        The exit status: 0 on success; 2 when --every is below 1, RUN is no usable run folder, or the format's
        package is missing.
    """
    from ..analysis.export import export_run
    from ..run.folder import RunFolderError

    if args.every < 1:
        print(f"omm-coreshell export: --every must be >= 1, got {args.every}", file=sys.stderr)
        return 2
    try:
        files = export_run(Path(args.run_dir), args.format, every=args.every, out=args.out)
    except (RunFolderError, RuntimeError) as exc:
        print(f"omm-coreshell export: {exc}", file=sys.stderr)
        return 2
    shown = files if len(files) <= 3 else [files[0], f"... {len(files) - 2} more ...", files[-1]]
    print("wrote " + ", ".join(map(str, shown)))
    return 0
