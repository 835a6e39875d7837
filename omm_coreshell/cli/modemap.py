"""``omm-coreshell modemap``."""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

import numpy as np
import pandas as pd

from ..sweep.collect import collect
from ..sweep.modemap import plot_modemap


def _parse_where(items) -> list[tuple[str, str]]:
    out = []
    for item in items or []:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise ValueError(f"--where {item!r}: expected COLUMN=VALUE")
        out.append((key.strip(), value.strip()))
    return out


def select(summary: pd.DataFrame, where: list[tuple[str, str]]) -> pd.DataFrame:
    """Rows whose ``column`` equals ``value`` for every (column, value).

    A value that reads as a number is compared to a relative 1e-9, else as a string.

    Parameters
    ----------
    summary : DataFrame
        The sweep's table.
    where : list of tuple (str, str)
        (column, value) pairs, as ``--where COLUMN=VALUE`` gives them.

    Returns
    -------
    DataFrame
        The rows kept.

    Raises
    ------
    KeyError
        If a column is not in ``summary``.
    """
    df = summary
    for key, value in where:
        if key not in df.columns:
            raise KeyError(f"--where {key}: the summary has no column {key!r}")
        col = df[key]
        try:
            target = float(value)
            mask = np.isclose(pd.to_numeric(col, errors="coerce"), target, rtol=1e-9, atol=0)
        except ValueError:
            mask = col.astype(str) == value
        df = df[mask]
    return df


def add_arguments(p) -> None:
    """The options of ``omm-coreshell modemap``.

    Parameters
    ----------
    p : argparse.ArgumentParser
        The subcommand's parser; the arguments are added to it.
    """
    p.add_argument("dir", help="sweep folder (its summary.parquet is read, made by collect if absent)")
    p.add_argument("--x", default="L_over_L0", help="column along x (default L_over_L0)")
    p.add_argument("--y", default="gap", help="column along y: one band per point (default gap)")
    p.add_argument(
        "--where",
        action="append",
        metavar="COLUMN=VALUE",
        help="keep only rows with this value (repeatable), e.g. --where t=0.23",
    )
    p.add_argument("--log-y", action="store_true", help="logarithmic y axis (e.g. for ks)")
    p.add_argument("--out", help="output path without suffix (default DIR/modemap_<y>); writes .png and .svg")
    p.add_argument("--title", help="figure title")


def main(args) -> int:
    """``omm-coreshell modemap DIR``: draw the mode map into DIR/modemap_<y>.png and .svg (or --out).

    DIR/summary.parquet is read, or made by :func:`~omm_coreshell.sweep.collect.collect` when absent.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed arguments (:func:`add_arguments`).

    Returns
    -------
    int
        The exit status: 0 on success; 2 when no rows are left to draw, or on a missing file or column or a
        bad ``--where``.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder = Path(args.dir)
    path = folder / "summary.parquet"
    try:
        summary = pd.read_parquet(path) if path.exists() else collect(folder)
        summary = select(summary, _parse_where(args.where))
        if summary.empty:
            print("omm-coreshell modemap: no rows left to draw", file=sys.stderr)
            return 2
        if "modes" not in summary or summary["modes"].isna().all():
            warnings.warn(
                "no frame has modes (the mode analysis has not run); the map shows the frames only",
                stacklevel=1,
            )
        others = [
            c
            for c in ("t", "ks", "v", "R0", "L0", "plasticity", "temperature", "gap")
            if c in summary and c not in (args.x, args.y) and summary[c].nunique() > 1
        ]
        if others:
            print(
                f"omm-coreshell modemap: points differ also in {', '.join(others)}; they share bands "
                "(choose with --where)",
                file=sys.stderr,
            )
        fig, ax = plt.subplots(figsize=(7.5, 4.5), constrained_layout=True)
        plot_modemap(summary, args.x, args.y, ax=ax, log_y=args.log_y, title=args.title)
    except (FileNotFoundError, KeyError, ValueError) as exc:
        print(f"omm-coreshell modemap: {exc}", file=sys.stderr)
        return 2
    stem = Path(args.out) if args.out else folder / f"modemap_{args.y}"
    for suffix in (".png", ".svg"):
        fig.savefig(f"{stem}{suffix}", dpi=150)
    plt.close(fig)
    print(f"wrote {stem}.png and {stem}.svg")
    return 0
