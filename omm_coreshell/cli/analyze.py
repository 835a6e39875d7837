"""``omm-coreshell analyze``."""

from __future__ import annotations

import sys
from pathlib import Path

import pandas as pd

from ..analysis.pipeline import analyze_run
from .options import count, positive


def add_arguments(p) -> None:
    """The ``omm-coreshell analyze`` arguments.

    Parameters
    ----------
    p : argparse.ArgumentParser
        The subcommand's parser; the arguments are added to it, and the modes (MODES, in order) to
        its description.
    """
    from ..analysis.modes import MODES

    p.description = f"{p.description} The modes: {', '.join(MODES)}."
    p.add_argument(
        "run_dir", metavar="DIR", help="a run folder (scene.toml, report.csv, topology.pdb, trajectory.dcd)"
    )
    p.add_argument("--every", type=count, default=1, help="analyze every n-th trajectory frame (default 1)")
    p.add_argument(
        "--at",
        type=positive,
        nargs="*",
        default=(),
        metavar="L_OVER_L0",
        help="also picture the frames nearest these L/L0",
    )
    p.add_argument("--no-pictures", action="store_true", help="do not write pictures/")


def main(args) -> int:
    """``omm-coreshell analyze DIR``: write modes.csv, transitions.csv, response.png, pictures/.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed arguments (:func:`add_arguments`).

    Returns
    -------
    int
        The exit status: 0 on success; 2 when DIR is no run folder, --every is below 1 or the scene is
        invalid.
    """
    from ..model.scene import SceneError

    run_dir = Path(args.run_dir)
    from ..run.folder import not_a_run_folder

    problem = not_a_run_folder(run_dir)
    if problem:
        print(f"omm-coreshell analyze: {problem}", file=sys.stderr)
        return 2
    if args.every < 1:
        print("omm-coreshell analyze: --every must be >= 1", file=sys.stderr)
        return 2
    try:
        df = analyze_run(
            run_dir,
            every=args.every,
            progress=not args.quiet,
            pictures=not args.no_pictures,
            picture_at=args.at,
        )
    except SceneError as exc:
        print(f"omm-coreshell analyze: {exc}", file=sys.stderr)
        return 2
    tr = pd.read_csv(run_dir / "transitions.csv")
    print(
        f"{len(df)} frames analyzed; modes seen: "
        f"{', '.join(sorted({m for s in df['modes'].fillna('') for m in s.split(';') if m})) or 'none'}; "
        f"{len(tr)} transitions"
    )
    print(
        f"wrote {run_dir / 'modes.csv'}, {run_dir / 'transitions.csv'}, {run_dir / 'response.png'}"
        + ("" if args.no_pictures else f", {run_dir / 'pictures'}/")
    )
    return 0
