"""The study's mode map: which modes the shell shows against two axes
(``omm-coreshell modemap DIR --x L_over_L0 --y gap``).

Each point of a sweep is a horizontal band at its ``y`` value (gap, ks, ...);
along the band, each analyzed frame is a cell spanning ``x`` (L/L0) half-way
to its neighbouring frames, filled with the colour of its mode.  A cell where
several modes coexist is split into stripes, one per mode, in the order of
:data:`MODE_ORDER`, so coexistence reads as a striped band.  Frames without
mode analysis are drawn hatched grey ("not analyzed"); failed points are
labelled.

:func:`mode_cells` computes the cells (plain data, tested on its own);
:func:`plot_modemap` draws them and returns the Axes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd

__all__ = [
    "MODE_ORDER",
    "MODE_COLORS",
    "UNANALYZED",
    "Cell",
    "band_edges",
    "mode_cells",
    "plot_modemap",
    "parse_modes",
]

#: The modes of docs/model.md, in the order they are stacked in a split cell.
MODE_ORDER = ("smooth", "groove", "bend", "spiral", "ladder", "diamond", "wrinkle", "sagging")
MODE_COLORS = {
    "smooth": "#d9d9d9",
    "groove": "#8c564b",
    "bend": "#9467bd",
    "spiral": "#1f77b4",
    "ladder": "#17becf",
    "diamond": "#d62728",
    "wrinkle": "#ff7f0e",
    "sagging": "#2ca02c",
}
#: The label of frames without mode analysis.
UNANALYZED = "not analyzed"
_EXTRA_COLORS = ("#e377c2", "#bcbd22", "#7f7f7f", "#aec7e8", "#98df8a")


@dataclass(frozen=True)
class Cell:
    """One rectangle of the map: x in [x0, x1], y in [y0, y1], filled with ``mode``.

    Parameters
    ----------
    x0, x1 : float
        The cell's extent along x, in the units of the x column.
    y0, y1 : float
        The cell's (or stripe's) extent along y, in the units of the y column.
    mode : str
        A mode name or :data:`UNANALYZED`.
    point : str
        The sweep point the cell belongs to.
    band0, band1 : float, default nan
        The point's band spans y in [band0, band1].
    """

    x0: float
    x1: float
    y0: float
    y1: float
    mode: str
    point: str
    band0: float = math.nan
    band1: float = math.nan


def parse_modes(value) -> tuple[str, ...] | None:
    """Parse a ``modes`` cell: 'wrinkle;diamond' -> ('diamond', 'wrinkle').

    Parameters
    ----------
    value : str, float or None
        A ';'-separated set of mode names (blanks around names ignored), or None or NaN.

    Returns
    -------
    tuple of str or None
        The names in :data:`MODE_ORDER`, unknown names after it alphabetically; '' -> () (analyzed, no
        mode named: drawn as smooth); None or NaN -> None (not analyzed).
    """
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return None
    names = {m.strip() for m in str(value).split(";") if m.strip()}
    known = [m for m in MODE_ORDER if m in names]
    return tuple(known + sorted(names - set(MODE_ORDER)))


def band_edges(values, log: bool = False) -> np.ndarray:
    """Edges of cells centred on sorted distinct ``values``.

    The midpoints between neighbours, and half a spacing beyond the ends (one value: +-0.5, or
    x/sqrt(10), x*sqrt(10) with ``log``).  With ``log`` the midpoints are geometric.

    Parameters
    ----------
    values : array_like of float
        The cell centres, in any order, repeats allowed.
    log : bool, default False
        Geometric midpoints (a logarithmic axis).

    Returns
    -------
    ndarray, shape (n_values + 1,)
        The edges, ascending; ``n_values`` is the number of distinct values.

    Raises
    ------
    ValueError
        With ``log``, if a value is not positive.
    """
    v = np.sort(np.unique(np.asarray(values, dtype=float)))
    if log:
        if np.any(v <= 0):
            raise ValueError("a logarithmic axis needs positive values")
        return np.exp(band_edges(np.log(v))) if len(v) > 1 else np.array([v[0] / 10**0.5, v[0] * 10**0.5])
    if len(v) == 1:
        return np.array([v[0] - 0.5, v[0] + 0.5])
    mid = (v[1:] + v[:-1]) / 2
    return np.concatenate([[v[0] - (mid[0] - v[0])], mid, [v[-1] + (v[-1] - mid[-1])]])


def mode_cells(
    summary: pd.DataFrame, x: str = "L_over_L0", y: str = "gap", log_y: bool = False
) -> list[Cell]:
    """The cells of the map of ``summary`` (collect's table).

    Bands: one per point, at its ``y``; points sharing a ``y`` split that band's
    height equally (sorted by point).  Along x, each row is a cell from half-way to
    the previous row's x to half-way to the next (:func:`band_edges`); a row with
    k modes is k stripes of equal height.  Runs of consecutive cells with the same
    stripes are merged into one rectangle each.  Rows without x or y are left out.

    Parameters
    ----------
    summary : DataFrame
        The sweep's table (:func:`omm_coreshell.sweep.collect.collect`): columns ``point``, ``x``, ``y``
        and optionally ``modes`` (without it every row is :data:`UNANALYZED`).
    x : str, default "L_over_L0"
        The column along x.
    y : str, default "gap"
        The column along y.
    log_y : bool, default False
        Band edges and stripe heights geometric along y (for a logarithmic y axis).

    Returns
    -------
    list of Cell
        The rectangles, band by band (ascending y), then along x; empty when no row has both x and y.

    Raises
    ------
    KeyError
        If ``summary`` lacks the ``x``, ``y`` or ``point`` column.
    """
    for col in (x, y, "point"):
        if col not in summary.columns:
            raise KeyError(f"the summary has no column {col!r}; columns: {', '.join(summary.columns)}")
    df = summary.dropna(subset=[x, y])
    if df.empty:
        return []
    modes_col = summary["modes"] if "modes" in summary.columns else pd.Series(None, index=summary.index)
    y_edges = band_edges(df[y], log=log_y)
    y_values = np.sort(np.unique(df[y].astype(float)))
    cells: list[Cell] = []
    for j, yv in enumerate(y_values):
        points = sorted(df.loc[df[y].astype(float) == yv, "point"].unique())
        lo, hi = y_edges[j], y_edges[j + 1]
        if log_y:
            lo, hi = math.log(lo), math.log(hi)
        for k, point in enumerate(points):
            b0 = lo + (hi - lo) * k / len(points)
            b1 = lo + (hi - lo) * (k + 1) / len(points)
            rows = df[df["point"] == point].sort_values(x)
            xs = rows[x].to_numpy(dtype=float)
            x_edges = band_edges(xs) if len(np.unique(xs)) == len(xs) else _edges_with_repeats(xs)
            sets = [parse_modes(m) for m in modes_col.loc[rows.index]]
            stripes = [(UNANALYZED,) if s is None else (s or ("smooth",)) for s in sets]
            start = 0
            for i in range(1, len(rows) + 1):
                if i < len(rows) and stripes[i] == stripes[start]:
                    continue
                group = stripes[start]
                for s, mode in enumerate(group):
                    c0 = b0 + (b1 - b0) * s / len(group)
                    c1 = b0 + (b1 - b0) * (s + 1) / len(group)
                    e0, e1 = (math.exp(b0), math.exp(b1)) if log_y else (b0, b1)
                    if log_y:
                        c0, c1 = math.exp(c0), math.exp(c1)
                    cells.append(Cell(float(x_edges[start]), float(x_edges[i]), c0, c1, mode, point, e0, e1))
                start = i
    return cells


def _edges_with_repeats(xs: np.ndarray) -> np.ndarray:
    """Cell edges for sorted xs that may repeat (a wall at rest): midpoints, degenerate where equal."""
    if len(xs) == 1:
        return np.array([xs[0] - 0.5, xs[0] + 0.5])
    mid = (xs[1:] + xs[:-1]) / 2
    return np.concatenate([[xs[0] - (mid[0] - xs[0])], mid, [xs[-1] + (xs[-1] - mid[-1])]])


def _color(mode: str, extra: dict) -> str:
    if mode in MODE_COLORS:
        return MODE_COLORS[mode]
    if mode == UNANALYZED:
        return "#f2f2f2"
    if mode not in extra:
        extra[mode] = _EXTRA_COLORS[len(extra) % len(_EXTRA_COLORS)]
    return extra[mode]


_LABELS = {
    "L_over_L0": "$L/L_0$",
    "gap": "gap $R_0 - R_{in}$ ($\\sigma$)",
    "ks": "$k_s$ ($\\epsilon/\\sigma^2$)",
    "t": "thickness $t$ ($\\sigma$)",
    "v": "$v$ ($\\sigma/\\tau$)",
    "R_in": "$R_{in}$ ($\\sigma$)",
}


def plot_modemap(
    summary: pd.DataFrame,
    x: str = "L_over_L0",
    y: str = "gap",
    ax=None,
    log_y: bool = False,
    title: str | None = None,
):
    """Draw the mode map of ``summary`` (collect's table) on ``ax``; return the Axes.

    Bands and cells as in :func:`mode_cells`; a legend of the modes present (in
    :data:`MODE_ORDER`); for x = L_over_L0 the x axis runs from 1 down
    (compression reads left to right); failed points are labelled at their band.

    Parameters
    ----------
    summary : DataFrame
        The sweep's table, as for :func:`mode_cells`; a ``status`` column marks failed points.
    x : str, default "L_over_L0"
        The column along x.
    y : str, default "gap"
        The column along y; its distinct values are the y ticks.
    ax : matplotlib.axes.Axes, optional
        Where to draw; a new 7.5 x 4.5 inch bare Figure (no pyplot) when None.
    log_y : bool, default False
        A logarithmic y axis.
    title : str, optional
        The Axes title.

    Returns
    -------
    matplotlib.axes.Axes
        The Axes drawn on.
    """
    from matplotlib.patches import Patch, Rectangle

    from ..analysis.plot import new_figure

    if ax is None:
        ax = new_figure(figsize=(7.5, 4.5), constrained_layout=True).subplots()
    cells = mode_cells(summary, x, y, log_y=log_y)
    extra: dict = {}
    present = []
    for c in cells:
        color = _color(c.mode, extra)
        hatch = "//" if c.mode == UNANALYZED else None
        ax.add_patch(
            Rectangle(
                (c.x0, c.y0),
                c.x1 - c.x0,
                c.y1 - c.y0,
                facecolor=color,
                edgecolor="none",
                hatch=hatch,
                linewidth=0,
                label=c.mode,
            )
        )
        if c.mode not in present:
            present.append(c.mode)
    if cells:
        ax.set_xlim(min(c.x0 for c in cells), max(c.x1 for c in cells))
        ax.set_ylim(min(c.y0 for c in cells), max(c.y1 for c in cells))
        # white lines between bands, so that a band split by coexisting modes reads as one band
        for edge in {c.band0 for c in cells} | {c.band1 for c in cells}:
            ax.axhline(edge, color="white", linewidth=1.5)
    if log_y:
        ax.set_yscale("log")
    ys = np.sort(np.unique(summary[y].dropna().astype(float))) if y in summary else []
    if len(ys):
        ax.set_yticks(ys)
        ax.set_yticklabels([f"{v:g}" for v in ys])
        if log_y:
            ax.minorticks_off()
    if x == "L_over_L0":
        ax.invert_xaxis()
    if "status" in summary.columns:
        failed = summary[summary["status"] == "failed"].dropna(subset=[y])
        for _, row in failed.drop_duplicates("point").iterrows():
            xpos = ax.get_xlim()[1] if cells else 0.5
            ax.text(
                xpos,
                float(row[y]),
                " failed",
                va="center",
                ha="left",
                fontsize=8,
                color="#b00000",
                clip_on=False,
            )
    ax.set_xlabel(_LABELS.get(x, x))
    ax.set_ylabel(_LABELS.get(y, y))
    order = [m for m in MODE_ORDER if m in present] + [m for m in present if m not in MODE_ORDER]
    handles = [
        Patch(facecolor=_color(m, extra), hatch="//" if m == UNANALYZED else None, label=m) for m in order
    ]
    if handles:
        ax.legend(
            handles=handles,
            title="modes",
            loc="upper left",
            bbox_to_anchor=(1.02, 1.0),
            frameon=False,
            fontsize=8,
            title_fontsize=9,
        )
    if title:
        ax.set_title(title)
    return ax
