"""The study's figures, drawn on bare Figures of :mod:`omm_coreshell.analysis.plot` (no pyplot).

One function per kind of experiment: the mode map (:func:`mode_map_figure`), the force curves
(:func:`force_figure`), the releases (:func:`release_figure`) and the montage of shell pictures of a
response (:func:`shell_montage`); the response's four panels are
:func:`~omm_coreshell.analysis.plot.plot_response` itself.  Each takes tables (what
:mod:`omm_coreshell.study.experiments` computed) and returns the Figure; none touches pyplot or the
session's backend.  Reduced LJ units.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.image import imread

from ..analysis.plot import new_figure
from ..analysis.relaxation import energy_ratio, plot_recoil, plot_relaxation
from ..sweep.modemap import plot_modemap

__all__ = ["mode_map_figure", "force_figure", "release_figure", "shell_montage"]


def mode_map_figure(summary: pd.DataFrame, y: str, log_y: bool = False, title: str = ""):
    """The mode map of a collected sweep folder: modes against L/L0 and ``y``.

    Parameters
    ----------
    summary : DataFrame
        :func:`~omm_coreshell.sweep.collect.collect`'s table of the experiment's points.
    y : str
        The column along y ("gap", "ks").
    log_y : bool, default False
        A logarithmic y axis.
    title : str, default ""
        The Axes title.

    Returns
    -------
    matplotlib.figure.Figure
        The figure (8 x 4.2 inches).
    """
    fig = new_figure(figsize=(8, 4.2), constrained_layout=True)
    plot_modemap(summary, x="L_over_L0", y=y, ax=fig.subplots(), log_y=log_y, title=title)
    return fig


def shell_montage(run_dir: Path, transitions: pd.DataFrame, path: Path, n: int = 4) -> Path | None:
    """One PNG of up to ``n`` shell pictures of analyze_run: the first frame after each of the
    first changes of modes, and the last frame.

    Parameters
    ----------
    run_dir : Path
        The run folder (its ``pictures/shell_<step>.png``).
    transitions : DataFrame
        transitions.csv (its ``modes`` rows give the steps).
    path : Path
        The PNG to write.
    n : int, default 4
        The most pictures.

    Returns
    -------
    Path or None
        ``path``, or None when the run has no pictures.
    """
    pics = sorted((run_dir / "pictures").glob("shell_*.png")) if (run_dir / "pictures").exists() else []
    if not pics:
        return None
    by_step = {int(p.stem.split("_")[1]): p for p in pics}
    steps = np.array(sorted(by_step))
    chosen = []
    for s in transitions.loc[transitions["kind"] == "modes", "step"] if len(transitions) else []:
        later = steps[steps >= s]
        if len(later) and by_step[int(later[0])] not in chosen:
            chosen.append(by_step[int(later[0])])
    chosen = chosen[: n - 1] + [by_step[int(steps[-1])]]
    chosen = list(dict.fromkeys(chosen))
    fig = new_figure(figsize=(8, 3.2 * len(chosen)))
    axes = fig.subplots(len(chosen), 1, squeeze=False)
    for ax, p in zip(axes[:, 0], chosen):
        ax.imshow(imread(p))
        ax.set_axis_off()
    fig.tight_layout(pad=0.2)
    fig.savefig(path, dpi=60)
    return path


def _mark_jumps(ax, transitions: pd.DataFrame, L0: float, color) -> None:
    """Open circles at every jump of F (transitions.csv), at L0 - L and the force just before."""
    if not len(transitions):
        return
    j = transitions[transitions["kind"] == "jump_F"]
    before = pd.to_numeric(j["before"], errors="coerce")  # the column also holds mode names
    ax.plot(
        (1 - j["L_over_L0"].to_numpy(float)) * L0,
        before.to_numpy(float),
        "o",
        mfc="none",
        mec=color,
        ms=4,
        mew=0.8,
    )


def force_figure(curves: list, table: pd.DataFrame, groups: bool, title: str):
    """Force curves F against L0 - L, the jumps of F marked.

    Parameters
    ----------
    curves : list of tuple
        (label, variable, L0 - L, F, transitions) per point, in the order of ``table``'s rows.
    table : DataFrame
        One row per point (columns label, variable, L0).
    groups : bool
        One panel per varied variable, each with the base curve (force_curves); else one panel.
    title : str
        The figure's title.

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    L0 = dict(zip(table["label"], table["L0"]))
    if groups:
        variables = [v for v in dict.fromkeys(table["variable"]) if v != "base"]
        fig = new_figure(figsize=(3.6 * max(1, len(variables)), 3.6), constrained_layout=True)
        axes = fig.subplots(1, max(1, len(variables)), squeeze=False)
        for ax, var in zip(axes[0], variables):
            for label, v, x, F, tr in curves:
                if v in (var, "base"):
                    (line,) = ax.plot(x, F, lw=0.9, label=label.split(": ")[-1])
                    _mark_jumps(ax, tr, float(L0[label]), line.get_color())
            ax.set_title(f"varying {var}")
            ax.set_xlabel(r"$L_0 - L$ ($\sigma$)")
            ax.legend(frameon=False, fontsize=7)
            ax.tick_params(direction="in", top=True, right=True)
        axes[0][0].set_ylabel(r"$F$ ($\epsilon/\sigma$)")
    else:
        fig = new_figure(figsize=(5.5, 3.8), constrained_layout=True)
        ax = fig.subplots()
        for label, v, x, F, tr in curves:
            (line,) = ax.plot(x, F, lw=0.9, label=label)
            _mark_jumps(ax, tr, float(L0[label]), line.get_color())
        ax.set_xlabel(r"$L_0 - L$ ($\sigma$)")
        ax.set_ylabel(r"$F$ ($\epsilon/\sigma$)")
        ax.legend(frameon=False, fontsize=8)
        ax.tick_params(direction="in", top=True, right=True)
    fig.suptitle(title, fontsize=10)
    return fig


def release_figure(panels: list, title: str):
    """Recoil and relaxation of each release, one row of two panels per release.

    Parameters
    ----------
    panels : list of tuple
        (label, report, result) per release: its report.csv and
        :func:`~omm_coreshell.analysis.relaxation.analyze_release`'s result.
    title : str
        The figure's title.

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    fig = new_figure(figsize=(9, 3.2 * len(panels)), constrained_layout=True)
    axes = fig.subplots(len(panels), 2, squeeze=False)
    for (label, df, res), (a1, a2) in zip(panels, axes):
        t = df["t_release"].to_numpy()
        plot_recoil(t, df["v_recoil"].to_numpy(), ax=a1)
        plot_relaxation(
            t, energy_ratio(df["E_total"].to_numpy()), res["fit"], res["steps"], res["untyings"], ax=a2
        )
        a1.set_title(f"{label}: recoil", fontsize=9)
        a2.set_title(f"{label}: relaxation", fontsize=9)
    fig.suptitle(title, fontsize=10)
    return fig
