"""No clipped legends: every figure the package draws, at its default size and with as many legend
entries as a run can give (every mode and coexisting pairs), has each legend inside the figure, and
the response figure's legend above its panels (not over them)."""

import numpy as np
import pandas as pd
import pytest

from omm_coreshell.analysis import relaxation
from omm_coreshell.analysis.modes import MODES
from omm_coreshell.analysis.plot import plot_response
from omm_coreshell.study import figures
from omm_coreshell.sweep.modemap import plot_modemap

#: Labels as modes.csv writes them: every mode alone and sets of coexisting ones, long enough that six
#: columns of them are wider than the response figure (the legend that was clipped at both edges).
LABELS = [
    *MODES,
    "diamond;wrinkle",
    "spiral;ladder",
    "groove;sagging",
    "bend;diamond",
    "groove;spiral;ladder;sagging",
    "diamond;wrinkle;sagging",
    "bend;diamond;wrinkle",
    "groove;bend;spiral;ladder;diamond",
    "ladder;wrinkle;sagging",
]


def legend_problems(fig):
    """Legends of ``fig`` whose drawn extent leaves the figure (by more than half a pixel)."""
    renderer = fig._get_renderer()  # the Agg renderer, also for a Figure without a canvas of its own
    fig.draw(renderer)
    width, height = fig.bbox.width, fig.bbox.height
    legends = [*fig.legends, *(ax.get_legend() for ax in fig.axes)]
    problems = []
    for leg in (g for g in legends if g is not None):
        b = leg.get_window_extent(renderer)
        if b.x0 < -0.5 or b.y0 < -0.5 or b.x1 > width + 0.5 or b.y1 > height + 0.5:
            problems.append(f"x {b.x0:.0f}..{b.x1:.0f}, y {b.y0:.0f}..{b.y1:.0f} in {width:.0f}x{height:.0f}")
    assert legends and any(g is not None for g in legends), "the figure has no legend to check"
    return problems


def response_inputs(n=120):
    x = np.linspace(1.0, 0.75, n)
    curves = pd.DataFrame(
        {
            "L_over_L0": x,
            "Eb_Es": 0.1 + (1 - x),
            "E_tot_over_E0": 1 + 50 * (1 - x) ** 2,
            "F_over_F0": 1 + np.sin(40 * x),
            "Y": np.cos(30 * x),
        }
    )
    modes = pd.DataFrame({"L_over_L0": x, "modes": [LABELS[k * len(LABELS) // n] for k in range(n)]})
    transitions = pd.DataFrame({"L_over_L0": [0.95, 0.9, 0.85], "kind": ["jump_F", "kink_E", "mode"]})
    return curves, transitions, modes


def test_response_legend_inside_the_figure_and_above_the_panels():
    curves, transitions, modes = response_inputs()
    fig = plot_response(curves, transitions, modes, title="a run with every mode")
    assert legend_problems(fig) == []
    renderer = fig._get_renderer()
    legend = fig.legends[0].get_window_extent(renderer)
    assert len(fig.legends[0].get_texts()) == len(LABELS) + 3  # every band and the three lines
    for ax in fig.axes:
        assert ax.get_tightbbox(renderer).y1 <= legend.y0 + 0.5, "the legend overlaps a panel"


def test_response_legend_with_few_entries_stays_one_row():
    curves, transitions, _ = response_inputs()
    modes = pd.DataFrame({"L_over_L0": curves["L_over_L0"], "modes": "smooth"})
    fig = plot_response(curves, transitions, modes)
    assert legend_problems(fig) == []
    rows = {round(t.get_window_extent().y0) for t in fig.legends[0].get_texts()}
    assert len(fig.legends[0].get_texts()) == 4 and len(rows) == 1  # smooth and the three lines, one row


def modemap_summary():
    rows = []
    for point, gap in enumerate((1.0, 2.0, 4.0)):
        for k, x in enumerate(np.linspace(1.0, 0.8, 24)):
            label = LABELS[(k + point) % len(LABELS)]
            rows.append({"point": f"p{point}", "gap": gap, "L_over_L0": x, "modes": label})
    return pd.DataFrame(rows)


def test_mode_map_legend_inside_the_figure():
    ax = plot_modemap(modemap_summary(), x="L_over_L0", y="gap", title="every mode")
    assert legend_problems(ax.figure) == []
    assert legend_problems(figures.mode_map_figure(modemap_summary(), "gap", title="every mode")) == []


def release_report(n=200):
    t = np.linspace(0.0, 20.0, n)
    v = 0.3 * np.exp(-t) * np.sin(3 * t)
    return pd.DataFrame({"t_release": t, "v_recoil": v, "E_total": 100 * (1 + 2 * np.exp(-t / 3))})


def test_release_figures_legends_inside():
    df = release_report()
    t, y = df["t_release"].to_numpy(), relaxation.energy_ratio(df["E_total"].to_numpy())
    fit = relaxation.fit_relaxation(t, y)
    steps = pd.DataFrame({"t": [5.0, 9.0]})
    fig = relaxation.release_figure(df, fit, steps, untyings=[12.0])
    assert legend_problems(fig) == []
    result = {"fit": fit, "steps": steps, "untyings": [12.0]}
    fig = figures.release_figure([("thin", df, result), ("thick", df, result)], "releases")
    assert legend_problems(fig) == []


@pytest.mark.parametrize("groups", [False, True])
def test_force_figure_legends_inside(groups):
    x = np.linspace(0, 20, 50)
    table = pd.DataFrame(
        {
            "label": ["force: base", "force: L0 = 300", "force: R_in = 16", "force: v = -2e-4"],
            "variable": ["base", "L0", "R_in", "v"],
            "L0": [200.0, 300.0, 200.0, 200.0],
        }
    )
    transitions = pd.DataFrame({"L_over_L0": [0.95], "kind": ["jump_F"], "before": ["3.0"]})
    rows = enumerate(table.itertuples())
    curves = [(r.label, r.variable, x, (k + 1) * np.sqrt(x), transitions) for k, r in rows]
    assert legend_problems(figures.force_figure(curves, table, groups, "force curves")) == []
