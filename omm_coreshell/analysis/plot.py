"""Figures: the response panels and pictures of the shell (matplotlib, Agg canvas).

- :func:`plot_response` draws the study's four panels against L/L0 (E_b/E_s,
  E_tot/E_0, F/F_0, Y), compression running left to right (L/L0 falls), with
  transitions as thin vertical lines and the bands of L/L0 where each set of
  modes was seen shaded.
- :func:`plot_shell` draws one frame: a 3D view of the lattice's triangles
  coloured by the radial displacement ``w = r - R0`` (sigma) beside the
  unrolled map (azimuth in degrees, z in sigma) in the same colours, and the
  meridian (ring-mean r against ring-mean z), where folds show as the curve
  turning back.

Plot functions take ``ax=None`` (or ``fig=None``) and return what they drew on;
none calls ``plt.show()``.  New figures are bare ``matplotlib.figure.Figure``
objects on an Agg canvas: pyplot and the session's backend are never touched,
so importing this module in a notebook changes nothing there.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from .modes import MODES
from .shape import lattice_coordinates, lattice_triangles

__all__ = [
    "new_figure",
    "plot_response",
    "plot_curve",
    "mode_bands",
    "plot_shell",
    "plot_shell_3d",
    "plot_unrolled",
    "plot_meridian",
    "MODE_COLORS",
]

#: One colour per mode (a set of modes takes the colour of its last member in MODES order).
MODE_COLORS = {
    "smooth": "#dddddd",
    "groove": "#8dd3c7",
    "bend": "#bc80bd",
    "spiral": "#fdb462",
    "ladder": "#b3de69",
    "diamond": "#80b1d3",
    "wrinkle": "#bebada",
    "sagging": "#fb8072",
}

PANELS = [
    ("Eb_Es", r"$E_b/E_s$"),
    ("E_tot_over_E0", r"$E_{tot}/E_0$"),
    ("F_over_F0", r"$F/F_0$"),
    ("Y", r"$Y$ ($\epsilon/\sigma^3$)"),
]


def new_figure(**kwargs) -> Figure:
    """A bare Figure on an Agg canvas (no pyplot).

    Parameters
    ----------
    **kwargs
        Passed to :class:`matplotlib.figure.Figure` (figsize, dpi, ...).

    Returns
    -------
    matplotlib.figure.Figure
        The new figure.
    """
    fig = Figure(**kwargs)
    FigureCanvasAgg(fig)
    return fig


def mode_bands(x: np.ndarray, labels) -> list[tuple[float, float, str]]:
    """Contiguous runs of the same mode label, with the edges half-way between analyzed frames.

    Parameters
    ----------
    x : ndarray, shape (n,)
        L/L0 of the frames, in frame order.
    labels : sequence of str
        n labels (a ';'-separated set of modes each).

    Returns
    -------
    list of tuple (float, float, str)
        [(x_start, x_end, label)]; the outer edges lie half the first spacing beyond the end frames.
        Empty when there are no frames.
    """
    x = np.asarray(x, float)
    labels = list(labels)
    if not len(x):
        return []
    half = 0.5 * (x[1] - x[0]) if len(x) > 1 else 0.0
    mid = np.concatenate([[x[0] - half], 0.5 * (x[1:] + x[:-1]), [x[-1] + half]])
    out = []
    start = 0
    for i in range(1, len(x) + 1):
        if i == len(x) or labels[i] != labels[start]:
            out.append((float(mid[start]), float(mid[i]), labels[start]))
            start = i
    return out


def _label_color(label: str) -> str:
    names = [m for m in MODES if m in label.split(";")]
    return MODE_COLORS[names[-1]] if names else "#ffffff"


def plot_curve(curves: pd.DataFrame, column: str, ylabel: str, ax=None, transitions=None, bands=None):
    """One response panel: column against L/L0 (inverted axis).

    Parameters
    ----------
    curves : DataFrame
        Columns L_over_L0 and ``column`` (:func:`omm_coreshell.analysis.response.response_curves`).
    column : str
        The column drawn.
    ylabel : str
        The y axis label.
    ax : matplotlib.axes.Axes, optional
        Where to draw; default a new bare Figure's Axes.
    transitions : DataFrame, optional
        With L_over_L0 and kind ("jump", "kink", "mode..."): a vertical line at each.
    bands : list, optional
        Output of :func:`mode_bands`: shaded in the mode's colour, hatched where modes coexist.

    Returns
    -------
    matplotlib.axes.Axes
        The Axes drawn on.
    """
    if ax is None:
        ax = new_figure().subplots()
    for lo, hi, label in bands or []:
        ax.axvspan(lo, hi, color=_label_color(label), alpha=0.35, lw=0, zorder=0)
        if ";" in label:  # coexisting modes: hatch on top
            ax.axvspan(lo, hi, facecolor="none", edgecolor="0.6", hatch="//", lw=0, zorder=0)
    ax.plot(curves["L_over_L0"], curves[column], color="k", lw=0.9, zorder=3)
    if transitions is not None and len(transitions):
        styles = {"jump": ("tab:red", "-"), "kink": ("tab:blue", "--"), "mode": ("0.4", ":")}
        for _, t in transitions.iterrows():
            kind = str(t["kind"]).split("_")[0]
            c, ls = styles.get(kind, ("0.4", ":"))
            ax.axvline(t["L_over_L0"], color=c, ls=ls, lw=0.6, zorder=2)
    ax.set_ylabel(ylabel)
    ax.set_xlabel(r"$L/L_0$")
    if not ax.xaxis_inverted():
        ax.invert_xaxis()
    ax.tick_params(direction="in", top=True, right=True)
    return ax


def plot_response(
    curves: pd.DataFrame,
    transitions: pd.DataFrame | None = None,
    modes: pd.DataFrame | None = None,
    title: str = "",
    fig=None,
):
    """The four panels (E_b/E_s, E_tot/E_0, F/F_0, Y) against L/L0, with a legend of bands and lines.

    The Y panel's view is clipped to the 2nd..98th percentiles (padded) when it has more than 10 finite
    values, since the derivative spikes at jumps.

    Parameters
    ----------
    curves : DataFrame
        :func:`omm_coreshell.analysis.response.response_curves` output.
    transitions : DataFrame, optional
        transitions.csv (L_over_L0, kind).
    modes : DataFrame, optional
        modes.csv (L_over_L0, modes), for the bands.
    title : str, default ""
        The figure title.
    fig : matplotlib.figure.Figure, optional
        Where to draw; default a new 10 x 7.2 inch bare Figure.

    Returns
    -------
    matplotlib.figure.Figure
        The figure drawn on.
    """
    fig = fig or new_figure(figsize=(10, 7.2))
    axes = fig.subplots(2, 2, sharex=True)
    bands = mode_bands(modes["L_over_L0"], modes["modes"]) if modes is not None and len(modes) else []
    ylim_y = None
    y = curves["Y"].to_numpy(float)
    if np.isfinite(y).sum() > 10:  # the derivative spikes at jumps: clip the view to the bulk
        lo, hi = np.nanpercentile(y, [2, 98])
        pad = 0.15 * (hi - lo) or abs(hi) * 0.1 or 1.0
        ylim_y = (lo - pad, hi + pad)
    for ax, (col, label), tag in zip(axes.flat, PANELS, "abcd"):
        plot_curve(curves, col, label, ax=ax, transitions=transitions, bands=bands)
        ax.text(0.02, 0.95, f"({tag})", transform=ax.transAxes, va="top", fontsize=10)
        if col == "Y" and ylim_y is not None:
            ax.set_ylim(*ylim_y)
    for ax in axes[0]:
        ax.set_xlabel("")
    seen = []
    for _, _, label in bands:
        if label not in seen:
            seen.append(label)
    handles = [
        Patch(
            facecolor=_label_color(lb),
            alpha=0.5,
            hatch="//" if ";" in lb else None,
            edgecolor="0.6",
            label=lb.replace(";", " + "),
        )
        for lb in seen
    ]
    handles += [
        Line2D([], [], color="tab:red", lw=0.8, label="jump"),
        Line2D([], [], color="tab:blue", ls="--", lw=0.8, label="kink"),
        Line2D([], [], color="0.4", ls=":", lw=0.8, label="modes change"),
    ]
    bottom = top_legend(fig, handles, top=0.965, frameon=False, fontsize=8)
    if title:
        fig.suptitle(title, y=0.995, fontsize=10)
    fig.tight_layout(rect=(0, 0, 1, min(0.925, bottom)))
    return fig


def top_legend(fig, handles, top: float, max_columns: int = 6, **kwargs) -> float:
    """A figure legend centred at the top, in as many columns (up to ``max_columns``) as fit its width.

    With many entries or long labels (coexisting modes) a fixed number of columns runs past the
    figure's edges, which clips the legend; here the columns drop one by one until the legend's drawn
    width fits the figure (more rows instead).

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure.
    handles : list of matplotlib.artist.Artist
        The legend's entries (each with its label).
    top : float
        The legend's top, in figure fraction.
    max_columns : int, default 6
        The most columns.
    **kwargs
        Passed to :meth:`matplotlib.figure.Figure.legend` (fontsize, frameon, ...).

    Returns
    -------
    float
        The legend's bottom, in figure fraction (lay the panels out below it).
    """
    for ncol in range(max(1, min(len(handles), max_columns)), 0, -1):
        legend = fig.legend(
            handles=handles, loc="upper center", bbox_to_anchor=(0.5, top), ncol=ncol, **kwargs
        )
        box = legend.get_window_extent()
        if ncol == 1 or (box.x0 >= 0 and box.x1 <= fig.bbox.width):
            return box.y0 / fig.bbox.height
        legend.remove()


def _w_limits(w):
    v = float(np.nanpercentile(np.abs(w), 99)) if np.size(w) else 0.0
    return max(v, 0.05)


def plot_shell_3d(positions: np.ndarray, lattice, ax=None, vmax=None, cmap="RdBu_r", center=(0.0, 0.0)):
    """3D view of the shell's triangles coloured by w = r - R0 (mean of the three corners).

    Parameters
    ----------
    positions : ndarray, shape (n_beads, 3)
        Bead positions in sigma.
    lattice : ShellLattice
        The shell's lattice.
    ax : mpl_toolkits.mplot3d.Axes3D, optional
        Where to draw; default a new bare Figure's 3D Axes.
    vmax : float, optional
        Colour scale limit for w, in sigma (the scale is -vmax..vmax); default the 99th percentile of
        |w|, at least 0.05.
    cmap : str, default "RdBu_r"
        The colour map.
    center : tuple of float or "centroid", default (0.0, 0.0)
        The axis (x, y) in sigma; ``"centroid"`` uses the frame's mean x, y.

    Returns
    -------
    ax : mpl_toolkits.mplot3d.Axes3D
        The Axes drawn on.
    surf : Poly3DCollection
        The mappable (for a colour bar).
    """
    if ax is None:
        ax = new_figure().add_subplot(projection="3d")
    x = np.asarray(positions, float)
    sh = lattice_coordinates(x, lattice, center=center)
    w = sh.w.reshape(-1)
    vmax = vmax or _w_limits(w)
    tri = lattice_triangles(lattice)
    surf = ax.plot_trisurf(
        x[:, 0], x[:, 1], x[:, 2], triangles=tri, shade=False, linewidth=0, antialiased=False, cmap=cmap
    )
    surf.set_array(w[tri].mean(axis=1))
    surf.set_clim(-vmax, vmax)
    lo, hi = x.min(axis=0), x.max(axis=0)
    for setter, a, b in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), lo, hi):
        setter(a, b)
    ax.set_box_aspect(tuple(np.maximum(hi - lo, 1e-3)), zoom=0.95)
    ax.view_init(elev=15, azim=-60)
    ax.set_xlabel(r"$x$ ($\sigma$)", fontsize=8)
    ax.set_ylabel(r"$y$ ($\sigma$)", fontsize=8)
    ax.set_zlabel("")  # z is read off the map beside it
    ax.tick_params(labelsize=7)
    return ax, surf


def plot_unrolled(
    positions: np.ndarray,
    lattice,
    ax=None,
    vmax=None,
    cmap="RdBu_r",
    center=(0.0, 0.0),
    regions: dict | None = None,
):
    """The unrolled shell: azimuth (degrees) against z, coloured by w = r - R0 (sigma).

    Triangles spanning more than 90 degrees of azimuth (stretched across the map by a twist) are left
    out; where layers of a fold overlap, the outer one is drawn on top.

    Parameters
    ----------
    positions : ndarray, shape (n_beads, 3)
        Bead positions in sigma.
    lattice : ShellLattice
        The shell's lattice.
    ax : matplotlib.axes.Axes, optional
        Where to draw; default a new bare Figure's Axes.
    vmax : float, optional
        Colour scale limit for w, in sigma (the scale is -vmax..vmax); default the 99th percentile of
        |w|, at least 0.05.
    cmap : str, default "RdBu_r"
        The colour map.
    center : tuple of float or "centroid", default (0.0, 0.0)
        The axis (x, y) in sigma; ``"centroid"`` uses the frame's mean x, y.
    regions : dict, optional
        Mode -> (z_lo, z_hi) in sigma, drawn as brackets at the right edge.

    Returns
    -------
    ax : matplotlib.axes.Axes
        The Axes drawn on.
    mappable : matplotlib.collections.TriMesh
        The mappable (for a colour bar).
    """
    if ax is None:
        ax = new_figure().subplots()
    x = np.asarray(positions, float)
    sh = lattice_coordinates(x, lattice, center=center)
    w = sh.w.reshape(-1)
    vmax = vmax or _w_limits(w)
    phi = np.degrees(sh.phi.reshape(-1))
    tri = lattice_triangles(lattice, wrap=False)
    # drop triangles that a large twist stretched across the map
    tri = tri[np.ptp(phi[tri], axis=1) <= 90]
    # where layers of a fold overlap, draw the outer layer last (on top)
    tri = tri[np.argsort(w[tri].mean(axis=1), kind="stable")]
    m = ax.tripcolor(phi, x[:, 2], tri, w, shading="gouraud", cmap=cmap, vmin=-vmax, vmax=vmax)
    ax.set_xlim(0, 360)
    ax.set_xticks([0, 90, 180, 270, 360])
    ax.set_xlabel("azimuth (degrees)")
    ax.set_ylabel(r"$z$ ($\sigma$)")
    for i, (mode, (lo, hi)) in enumerate(sorted((regions or {}).items())):
        xx = 366 + 10 * i
        ax.plot(
            [xx, xx], [lo, hi], color=MODE_COLORS.get(mode, "k"), lw=4, solid_capstyle="butt", clip_on=False
        )
        ax.text(xx, hi, mode, rotation=90, fontsize=7, va="bottom", ha="center", clip_on=False)
    return ax, m


def plot_meridian(positions: np.ndarray, lattice, ax=None, center=(0.0, 0.0)):
    """The meridian: ring-mean radius against ring-mean z (sigma), in lattice order.

    The range of each ring's radius is shaded, and R0 is a dotted line.  Folds show as the curve turning
    back.

    Parameters
    ----------
    positions : ndarray, shape (n_beads, 3)
        Bead positions in sigma.
    lattice : ShellLattice
        The shell's lattice.
    ax : matplotlib.axes.Axes, optional
        Where to draw; default a new bare Figure's Axes.
    center : tuple of float or "centroid", default (0.0, 0.0)
        The axis (x, y) in sigma; ``"centroid"`` uses the frame's mean x, y.

    Returns
    -------
    matplotlib.axes.Axes
        The Axes drawn on.
    """
    if ax is None:
        ax = new_figure().subplots()
    sh = lattice_coordinates(positions, lattice, center=center)
    rbar, zbar = sh.r.mean(axis=1), sh.z.mean(axis=1)
    ax.fill_betweenx(zbar, sh.r.min(axis=1), sh.r.max(axis=1), color="0.85", lw=0)
    ax.plot(rbar, zbar, color="k", lw=1.0)
    ax.axvline(lattice.R0, color="0.5", lw=0.6, ls=":")
    ax.set_xlabel(r"$r$ ($\sigma$)")
    ax.set_ylabel(r"$z$ ($\sigma$)")
    ax.set_title("meridian", fontsize=8)
    return ax


def plot_shell(
    positions: np.ndarray,
    lattice,
    title: str = "",
    fig=None,
    vmax=None,
    center=(0.0, 0.0),
    regions: dict | None = None,
):
    """A 3D view beside the unrolled map and the meridian, one colour bar (w = r - R0 in sigma).

    Parameters
    ----------
    positions : ndarray, shape (n_beads, 3)
        Bead positions in sigma.
    lattice : ShellLattice
        The shell's lattice.
    title : str, default ""
        The figure title.
    fig : matplotlib.figure.Figure, optional
        Where to draw; default a new 12 x 5 inch bare Figure.
    vmax : float, optional
        Colour scale limit for w, in sigma (the scale is -vmax..vmax); default the 99th percentile of
        |w|, at least 0.05.
    center : tuple of float or "centroid", default (0.0, 0.0)
        The axis (x, y) in sigma; ``"centroid"`` uses the frame's mean x, y.
    regions : dict, optional
        Mode -> (z_lo, z_hi) in sigma, bracketed beside the unrolled map (:func:`plot_unrolled`).

    Returns
    -------
    matplotlib.figure.Figure
        The figure drawn on.
    """
    fig = fig or new_figure(figsize=(12, 5.0))
    w = lattice_coordinates(positions, lattice, center=center).w
    vmax = vmax or _w_limits(w)
    gs = fig.add_gridspec(
        1, 4, width_ratios=(1.0, 1.4, 0.35, 0.04), wspace=0.3, left=0.0, right=0.94, bottom=0.11, top=0.9
    )
    ax3 = fig.add_subplot(gs[0], projection="3d")
    plot_shell_3d(positions, lattice, ax=ax3, vmax=vmax, center=center)
    ax2 = fig.add_subplot(gs[1])
    _, m = plot_unrolled(positions, lattice, ax=ax2, vmax=vmax, center=center, regions=regions)
    axm = fig.add_subplot(gs[2], sharey=ax2)
    plot_meridian(positions, lattice, ax=axm, center=center)
    axm.tick_params(labelleft=False)
    axm.set_ylabel("")
    cb = fig.colorbar(m, cax=fig.add_subplot(gs[3]))
    cb.set_label(r"radial displacement $r - R_0$ ($\sigma$)")
    if title:
        fig.suptitle(title, fontsize=10)
    return fig
