"""``omm-coreshell collect``."""

from __future__ import annotations

import sys
from pathlib import Path

from ..sweep.collect import collect
from .options import at_most


def add_arguments(p) -> None:
    """The options of ``omm-coreshell collect``.

    Parameters
    ----------
    p : argparse.ArgumentParser
        The subcommand's parser; the arguments are added to it.
    """
    p.add_argument("dir", help="sweep folder (what omm-coreshell sweep --out wrote)")
    p.add_argument(
        "--no-modes", action="store_true", help="skip the mode analysis: rows are report.csv's, modes empty"
    )
    p.add_argument(
        "--reanalyze",
        "--reanalyse",  # the spelling of 0.1, kept so that scripts keep working
        action="store_true",
        help="analyze every point again, even where its modes.csv is up to date",
    )
    p.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="analyze the points on this Dask cluster (address or scheduler file)",
    )
    p.add_argument(
        "--workers",
        type=at_most(4096),
        help="analyze the points on a LocalCluster of this many processes (default: here, one by one)",
    )


def main(args) -> int:
    """``omm-coreshell collect DIR``: write DIR/summary.parquet and DIR/summary.csv.

    With ``--scheduler`` or more than one ``--workers`` the points are analyzed on Dask.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed arguments (:func:`add_arguments`).

    Returns
    -------
    int
        The exit status: 0 on success; 2 when DIR holds no sweep points or the Dask cluster cannot be reached.
    """
    from contextlib import nullcontext

    from ..sweep.execute import dask_client

    try:
        parallel = args.scheduler or (args.workers or 1) > 1
        with dask_client(args.scheduler, args.workers) if parallel else nullcontext() as client:
            df = collect(args.dir, analysis=not args.no_modes, reanalyze=args.reanalyze, client=client)
    except FileNotFoundError as exc:
        print(f"omm-coreshell collect: {exc}", file=sys.stderr)
        return 2
    except (OSError, TimeoutError) as exc:
        print(f"omm-coreshell collect: cannot reach the Dask cluster: {exc}", file=sys.stderr)
        return 2
    n_points = df["point"].nunique()
    failed = df.loc[df["status"] == "failed", "point"].nunique()
    print(
        f"{len(df)} rows from {n_points} points ({failed} failed): "
        f"{Path(args.dir) / 'summary.parquet'}, {Path(args.dir) / 'summary.csv'}"
    )
    return 0
