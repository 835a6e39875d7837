"""The progress of a long quasistatic run (docs/results.md, "The full-size thick shell in the slow
limit"): its report.csv so far, and a figure of F(L) and of the force evaluations each increment
took, against L/L0 (where the increments shrink and the relaxations slow down ahead of a snap).

    python scripts/slow_run_progress.py RUN_DIR OUT_DIR

OUT_DIR gets ``progress.csv`` (report.csv's columns that matter here) and ``progress.png``.  Reads
the run folder only; safe beside the running run.  Reduced LJ units.

With ``--modes`` it also analyses the frames so far (on a copy of the folder's scene, report,
topology and trajectory, so nothing is written into the running run's folder) and writes
``modes_so_far.csv`` (modes.csv of those frames), ``mode_order_so_far.csv`` (each mode's first and
last frame, frames, median E_b/E_s on its region and where it starts), ``shells_so_far.png`` (the
shell at the first frame showing each mode, scripts/similar_figures.py), ``response_so_far.png`` (the study's
Fig. 3(c, d) quantities: E_b/E_s, E_tot/E_0, F/F_0 and Y against L/L0, transitions marked) and
``transitions_so_far.csv``.  Once the run has finished (status.json) the same files are written
without ``_so_far``: they are then the run's results.

    python scripts/slow_run_progress.py RUN_DIR OUT_DIR --modes
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402

COLUMNS = [
    "step",
    "L_over_L0",
    "F_wall",
    "F_wall_fixed",
    "E_stretch",
    "E_bend",
    "increment",
    "evaluations",
    "tries",
    "residual_force",
    "imbalance",
    "converged",
    "event",
]


def modes_so_far(run: Path, out: Path, suffix: str = "_so_far") -> None:
    """modes{suffix}.csv, shells{suffix}.png and the rest from a copy of the run's frames so far."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from similar_figures import mode_order, shells_at_onsets

    from omm_coreshell.analysis.pipeline import analyze_run, frame_count
    from omm_coreshell.model.scene import load_scene

    with tempfile.TemporaryDirectory() as tmp:
        copy = Path(tmp) / run.name
        copy.mkdir()
        for name in ("scene.toml", "report.csv", "topology.pdb", "trajectory.dcd", "status.json"):
            shutil.copy2(run / name, copy / name)
        print(f"{frame_count(copy / 'trajectory.dcd')} frames")
        modes = analyze_run(copy, pictures=False)
        modes.to_csv(out / f"modes{suffix}.csv", index=False, float_format="%.6g")
        order = mode_order(modes, load_scene(copy / "scene.toml").shell.length)
        order.to_csv(out / f"mode_order{suffix}.csv", index=False, float_format="%.6g")
        shells_at_onsets(copy, modes, out / f"shells{suffix}.png")
        # the study's Fig. 3(c, d) quantities against L/L0, transitions marked (analysis/response.py)
        shutil.copy2(copy / "response.png", out / f"response{suffix}.png")
        shutil.copy2(copy / "transitions.csv", out / f"transitions{suffix}.csv")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("run")
    p.add_argument("out")
    p.add_argument("--modes", action="store_true", help="analyse the frames so far too")
    args = p.parse_args()
    run, out = Path(args.run), Path(args.out)
    for name in ("report.csv", "status.json"):
        if not (run / name).is_file():
            sys.exit(f"slow_run_progress: {run} has no {name}: not a run folder, or one not started")
    report = pd.read_csv(run / "report.csv")
    missing = [c for c in COLUMNS if c not in report.columns]
    if missing:
        sys.exit(
            f"slow_run_progress: {run}/report.csv has no {', '.join(missing)}: "
            "not a quasistatic run (walls.protocol = 'quasistatic')"
        )
    report = report[COLUMNS]
    out.mkdir(parents=True, exist_ok=True)
    report.to_csv(out / "progress.csv", index=False, float_format="%.6g")
    status = json.loads((run / "status.json").read_text())
    fig, (a, b) = plt.subplots(2, 1, figsize=(8, 6.5), sharex=True, constrained_layout=True)
    x = report["L_over_L0"]
    a.plot(x, report["F_wall"], ".-", ms=3, lw=0.8, label="moving wall")
    a.plot(x, report["F_wall_fixed"], "--", lw=0.8, label="fixed wall")
    for _, e in report[report["event"] == 1].iterrows():
        a.axvline(e["L_over_L0"], color="C3", lw=0.8)
    a.set_ylabel(r"$F$ ($\epsilon/\sigma$)")
    a.legend(frameon=False, fontsize=8)
    a.set_title(
        f"{run.name}: {len(report) - 1} increments, {int(report['evaluations'].sum()):,} force evaluations,"
        f" {int(report['event'].sum())} events (red); status {status['status']} at {status['time']}",
        fontsize=9,
    )
    b.semilogy(x, report["evaluations"].clip(lower=1), ".-", ms=3, lw=0.8, label="evaluations")
    b2 = b.twinx()
    b2.semilogy(x, report["increment"].where(report["increment"] > 0), "C2.", ms=3, label="increment")
    b.set_ylabel("force evaluations of the increment")
    b2.set_ylabel(r"increment ($L/L_0$)", color="C2")
    b.set_xlabel(r"$L/L_0$")
    b.invert_xaxis()
    fig.savefig(out / "progress.png", dpi=100)
    plt.close(fig)
    if args.modes:
        modes_so_far(run, out, "" if status["status"] == "finished" else "_so_far")


if __name__ == "__main__":
    main()
