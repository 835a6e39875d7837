"""Figures and tables of runs at the study's proportions (docs/results.md, "Thick shells at the
study's proportions"): for each run folder, the mode analysis (omm_coreshell.analysis.pipeline), the
shell at every change of the set of modes (unrolled map and 3D view), the mode onsets with E_b/E_s on
each mode's region; for several, a mode map and the force curves side by side.

    python scripts/similar_figures.py OUT NAME=RUN_DIR [NAME=RUN_DIR ...] [--map KEY] [--force]
        [--title TEXT] [--copy]

OUT gets ``<NAME>_shells.png``, ``<NAME>_response.png`` and ``<NAME>_modes.csv`` (mode onsets) per
run; with ``--map gap`` (or ``ks``, a key of the scene) ``modemap.png`` of all runs; with ``--force``
``force.png`` (F against L0 - L, first jump of F marked) and ``force.csv``.  ``--copy`` analyses a
copy of each run folder (in OUT/.work/) instead of writing modes.csv and pictures into it (for runs
still going, or belonging to someone else).  Reduced LJ units.
"""

from __future__ import annotations

import argparse
import shutil
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from omm_coreshell.analysis.modes import detect_modes  # noqa: E402
from omm_coreshell.analysis.pipeline import analyze_run, iter_frames  # noqa: E402
from omm_coreshell.analysis.plot import plot_shell  # noqa: E402
from omm_coreshell.analysis.summaries import mode_onsets  # noqa: E402
from omm_coreshell.model.forces import lattice_of  # noqa: E402
from omm_coreshell.model.scene import load_scene  # noqa: E402
from omm_coreshell.study.scaling import groups  # noqa: E402
from omm_coreshell.sweep.modemap import plot_modemap  # noqa: E402


def shells_at_onsets(run: Path, modes: pd.DataFrame, path: Path, most: int = 8) -> list[int]:
    """One PNG: the shell (3D, unrolled, meridian) at the first frame showing each mode
    (``modes``: modes.csv), at most ``most`` with the last frame.  Returns the frame steps drawn."""
    scene = load_scene(run / "scene.toml")
    lat = lattice_of(scene)
    labels = modes["modes"].fillna("").tolist()
    steps = modes["step"].tolist()
    # the first frame showing each mode (in the order they appear), then the last frame
    first = {}
    for i, lab in enumerate(labels):
        for m in lab.split(";"):
            first.setdefault(m, i)
    pick = sorted(set(sorted(first.values())[: most - 1] + [len(labels) - 1]))
    want = {steps[i]: i for i in pick}
    R_in = scene.core.R_in if scene.core is not None else None
    figs = []
    for _, step, x in iter_frames(run):
        if step in want:
            i = want[step]
            fm = detect_modes(x, lat, scene.shell.R0, R_in, t=scene.shell.thickness)
            title = f"L/L0 = {modes['L_over_L0'].iloc[i]:.4f}: {fm.label().replace(';', ' + ')}"
            if fm.bulge is not None:
                b = fm.bulge
                title += f"  (bulge {b['amplitude']:.2f} sigma, winding {np.degrees(b['winding']):.0f} deg)"
            fig = plot_shell(
                x, lat, title=title, center=(0.0, 0.0) if R_in is not None else "centroid", regions=fm.regions
            )
            fig.canvas.draw()
            figs.append(np.asarray(fig.canvas.buffer_rgba()))
    fig, axes = plt.subplots(len(figs), 1, figsize=(10, 4.1 * len(figs)), squeeze=False)
    for ax, img in zip(axes[:, 0], figs):
        ax.imshow(img)
        ax.set_axis_off()
    fig.tight_layout(pad=0.2)
    fig.savefig(path, dpi=55)
    plt.close(fig)
    return [steps[i] for i in pick]


def where_it_starts(modes: pd.DataFrame, mode: str, L0: float) -> str:
    """Where a mode first shows: its region (z_lo, z_hi of modes.csv) in the first frame showing it,
    against the shell's length there (z from 0 at the fixed wall to L at the moving one): "moving
    end" (the region within the top 40%), "fixed end" (the bottom 40%), "whole length" (reaching
    within 10% of both ends; two regions at the two ends read so too, since modes.csv keeps one
    extent per mode), or "middle"."""
    rows = modes[modes["modes"].fillna("").str.split(";").apply(lambda ms: mode in ms)]
    if not len(rows) or f"{mode}_z_lo" not in rows:
        return ""
    r = rows.iloc[0]
    L = float(r["L_over_L0"]) * L0
    lo, hi = float(r[f"{mode}_z_lo"]) / L, float(r[f"{mode}_z_hi"]) / L
    if lo >= 0.6:
        return "moving end"
    if hi <= 0.4:
        return "fixed end"
    if lo <= 0.1 and hi >= 0.9:
        return "whole length"
    return "middle"


def mode_order(modes: pd.DataFrame, length: float) -> pd.DataFrame:
    """:func:`mode_onsets` of modes.csv with each mode's ``starts_at`` (:func:`where_it_starts`),
    ``length`` the shell's built length (the L of L_over_L0)."""
    on = mode_onsets(modes)
    on["starts_at"] = [where_it_starts(modes, m, length) for m in on["mode"]]
    return on


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("out")
    p.add_argument("runs", nargs="+", metavar="NAME=RUN_DIR")
    p.add_argument("--map", help="a mode map of the runs against this scene key (gap, ks, ...)")
    p.add_argument("--force", action="store_true", help="the force curves side by side")
    p.add_argument("--title", default="")
    p.add_argument("--copy", action="store_true", help="analyse copies of the run folders")
    p.add_argument("--no-shells", action="store_true")
    args = p.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    summary, force_rows, curves = [], [], []
    for item in args.runs:
        name, _, d = item.partition("=")
        run = Path(d)
        if args.copy:
            work = out / ".work" / name
            shutil.rmtree(work, ignore_errors=True)
            shutil.copytree(run, work, ignore=shutil.ignore_patterns("pictures", "checkpoint*"))
            run = work
        modes = analyze_run(run, pictures=False)
        scene = load_scene(run / "scene.toml")
        sh = scene.shell
        report = pd.read_csv(run / "report.csv")
        on = mode_order(modes, sh.length)
        on.insert(0, "run", name)
        g = groups(scene)
        for k, v in g.items():
            on[k] = v
        on.to_csv(out / f"{name}_modes.csv", index=False, float_format="%.6g")
        if (run / "response.png").exists():
            shutil.copy2(run / "response.png", out / f"{name}_response.png")
        if not args.no_shells:
            shells_at_onsets(run, modes, out / f"{name}_shells.png")
        gap = sh.R0 - scene.core.R_in if scene.core is not None else np.nan
        s = modes[["step", "L_over_L0", "modes", "n_sagging"]].copy()
        s.insert(0, "point", name)
        s.insert(1, "status", "finished")
        s["gap"] = gap
        s["ks"] = sh.ks
        summary.append(s)
        tr = pd.read_csv(run / "transitions.csv")
        jumps = tr[tr["kind"] == "jump_F"]
        force_rows.append(
            {
                "run": name,
                "R0": sh.R0,
                "L0": sh.L0,
                "t": sh.thickness,
                "gap": gap,
                "plasticity": sh.plasticity,
                "F_max": float(report["F_wall"].max()),
                "dL_at_F_max": float(sh.length - report["L"].iloc[int(report["F_wall"].idxmax())]),
                "first_jump_L_over_L0": float(jumps["L_over_L0"].iloc[0]) if len(jumps) else np.nan,
                "L_over_L0_reached": float(report["L_over_L0"].iloc[-1]),
                "modes": " > ".join(f"{m} ({x:.3f})" for m, x in zip(on["mode"], on["L_first"])),
            }
        )
        curves.append((name, sh.length - report["L"].to_numpy(float), report["F_wall"].to_numpy(float)))
    if args.map:
        table = pd.concat(summary, ignore_index=True)
        fig, ax = plt.subplots(figsize=(8, 1.2 + 0.7 * len(summary)), constrained_layout=True)
        plot_modemap(table, x="L_over_L0", y=args.map, ax=ax, title=args.title)
        fig.savefig(out / "modemap.png", dpi=110)
        plt.close(fig)
        table.to_csv(out / "modemap.csv", index=False, float_format="%.6g")
    if args.force:
        fig, ax = plt.subplots(figsize=(6, 4), constrained_layout=True)
        for name, x, F in curves:
            ax.plot(x, F, lw=0.9, label=name)
        ax.set_xlabel(r"$L_0 - L$ ($\sigma$)")
        ax.set_ylabel(r"$F$ ($\epsilon/\sigma$)")
        ax.legend(frameon=False, fontsize=8)
        ax.set_title(args.title, fontsize=9)
        fig.savefig(out / "force.png", dpi=110)
        plt.close(fig)
        pd.DataFrame(force_rows).to_csv(out / "force.csv", index=False, float_format="%.6g")
    pd.DataFrame(force_rows).to_csv(out / "runs.csv", index=False, float_format="%.6g")


if __name__ == "__main__":
    main()
