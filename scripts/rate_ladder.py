"""The rate ladder (issue 18; docs/results.md, "The rate ladder down to the slow limit"): the runs of
one or more rate-ladder sweeps (systems/sweeps/rate_ladder_*.toml), each point analysed, its modes in
order with their onsets, where each starts and E_b/E_s on its region; the onsets against |v| with the
quasistatic and adaptive limits beside them; F(L) and E(L) of every run; the shell at each mode's
first frame (one seed per rung).

    python scripts/rate_ladder.py OUT NAME=SWEEP_DIR[,DIR...] [NAME=SWEEP_DIR ...] [--no-shells]

A NAME may take several folders of runs, comma-separated (a sweep's and the quasistatic points run
again with the preconditioned relaxation, say).  A quasistatic run begun before protocol.json
recorded its relaxation is "quasistatic plain" (the plain L-BFGS): open squares left of the
preconditioned ones; a preconditioned one with walls.stability_check is "quasistatic checked":
stars between the two.

OUT gets ``ladder.csv`` (one row per run and mode), ``runs.csv`` (one per run: protocol, v, seed,
depth reached, force evaluations and their count per unit of L/L0, F_max, the first jump of F),
``<NAME>_onsets.png``, ``<NAME>_curves.png`` and ``<NAME>_<run>_shells.png``.  Unfinished points are
skipped (and listed).  A point is analysed in place (modes.csv, transitions.csv in its folder) once;
a second call reads them.  Reduced LJ units.
"""

from __future__ import annotations

import argparse
import json
import sys
from datetime import datetime
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from similar_figures import mode_order, shells_at_onsets  # noqa: E402

from omm_coreshell.analysis.pipeline import analyze_run  # noqa: E402
from omm_coreshell.analysis.plot import MODE_COLORS  # noqa: E402
from omm_coreshell.model.scene import load_scene  # noqa: E402

#: The study's order (docs/model.md), written on the figure: for the thick response shell and for
#: the thin one (told apart by R0/t: 8.7 and 43 in the study).
STUDY_ORDER = {
    "thick": "study (v = -1e-4): groove (either end) > spiral (two lines) > ladder (spirals as rails)"
    "\n> sagging",
    "thin": "study (v = -1e-4): diamond > diamond with wrinkles > sagging, all from the moving end",
}


#: Where each quasistatic kind sits on the onsets figure: |v| = (the slowest rung / 4) / this.
QUASISTATIC_SHIFT = {"quasistatic": 1.0, "quasistatic checked": 2.2, "quasistatic plain": 4.8}


def shell_kind(scene) -> str:
    return "thin" if scene.shell.R0 / scene.shell.t > 20 else "thick"


def run_label(scene, protocol: str | None = None) -> str:
    w = scene.walls
    p = protocol or w.mode
    return p.replace(" ", "_") if p.startswith("quasistatic") else f"{p} v={w.v:g}"


def quasistatic_kind(run: Path, scene) -> str:
    """ "quasistatic" (preconditioned relaxations, run/precondition.py), "quasistatic checked" (and
    walls.stability_check, run/stability.py) or "quasistatic plain" (the plain L-BFGS of the runs
    begun before protocol.json recorded the relaxation)."""
    state = json.loads((run / "protocol.json").read_text())["state"]
    if not state.get("preconditioned"):
        return "quasistatic plain"
    return "quasistatic checked" if scene.walls.quasistatic["stability_check"] else "quasistatic"


def evaluations(run: Path, report: pd.DataFrame, protocol: str) -> int:
    """Force evaluations the run spent: the quasistatic rows' ``evaluations``, else the steps."""
    if protocol.startswith("quasistatic"):
        return int(report["evaluations"].sum())
    return int(json.loads((run / "status.json").read_text())["step"])


def one_run(run: Path) -> tuple[dict, pd.DataFrame, pd.DataFrame, pd.DataFrame]:
    scene = load_scene(run / "scene.toml")
    modes = (
        pd.read_csv(run / "modes.csv") if (run / "modes.csv").exists() else analyze_run(run, pictures=False)
    )
    report = pd.read_csv(run / "report.csv")
    tr = pd.read_csv(run / "transitions.csv")
    protocol = scene.walls.mode
    if protocol == "quasistatic":
        protocol = quasistatic_kind(run, scene)
    on = mode_order(modes, scene.shell.length)
    depth = 1.0 - float(report["L_over_L0"].iloc[-1])
    n = evaluations(run, report, protocol)
    jumps = tr[tr["kind"] == "jump_F"]
    # wall time: from the folder's system.xml (written when the run starts) to its last status (a run
    # stopped and resumed counts its pause too: say so where it matters)
    end = datetime.fromisoformat(json.loads((run / "status.json").read_text())["time"]).timestamp()
    info = {
        "run": run.name,
        "protocol": protocol,
        "v": scene.walls.v,
        "seed": scene.dynamics.seed,
        "core_friction": scene.core.friction if scene.core is not None else 0.0,
        "n_beads": scene.shell.n_beads,
        "L_over_L0_reached": 1.0 - depth,
        "evaluations": n,
        "evaluations_per_unit_L_over_L0": n / depth if depth > 0 else np.nan,
        "wall_s": end - (run / "system.xml").stat().st_mtime,
        "F_max": float(report["F_wall"].max()),
        "first_jump_L_over_L0": float(jumps["L_over_L0"].iloc[0]) if len(jumps) else np.nan,
        "modes": " > ".join(
            f"{m} ({x:.3f}, {s})" for m, x, s in zip(on["mode"], on["L_first"], on["starts_at"])
        ),
    }
    if protocol.startswith("quasistatic"):
        info["events"] = int(report["event"].sum())
        info["max_residual_force"] = float(report["residual_force"].max())
    if protocol == "adaptive":
        info["time_held"] = float(report["held"].iloc[-1])
    return info, on, modes, report


def onsets_figure(name: str, kind: str, runs: pd.DataFrame, table: pd.DataFrame, path: Path) -> None:
    """Each mode's onset against |v| (log), the quasistatic limit left of the slowest rung (the runs
    with the stability test as stars further left, those with the plain L-BFGS as open squares
    further still), the adaptive runs as open markers at their top speed."""
    fig, ax = plt.subplots(figsize=(8, 5), constrained_layout=True)
    speeds = sorted({abs(v) for v, p in zip(runs["v"], runs["protocol"]) if p == "steady"})
    qx = min(speeds) / 4 if speeds else 1e-3
    jitter = {1: 0.94, 2: 1.06}
    seen = set()
    for _, r in table[table["mode"] != "smooth"].iterrows():
        info = runs.loc[runs["run"] == r["run"]].iloc[0]
        p = info["protocol"]
        if p.startswith("quasistatic"):
            x = qx / QUASISTATIC_SHIFT[p]
        else:
            x = abs(info["v"]) * (1.12 if p == "adaptive" else 1.0)
        x *= jitter.get(int(info["seed"]), 1.0)
        c = MODE_COLORS.get(r["mode"], "0.5")
        marker = {"steady": "o", "adaptive": "D", "quasistatic checked": "*"}.get(p, "s")
        face = "none" if p in ("adaptive", "quasistatic plain") else c
        label = r["mode"] if r["mode"] not in seen else None
        seen.add(r["mode"])
        ax.scatter(
            [x],
            [r["L_first"]],
            s=70 if marker == "*" else 36,
            marker=marker,
            facecolors=face,
            edgecolors=c,
            label=label,
            zorder=3,
        )
    ax.axvline(qx * 1.6, color="0.6", lw=0.8, ls="--")
    ax.set_xscale("log")
    kinds = [p for p in QUASISTATIC_SHIFT if p in set(runs["protocol"])]
    left = max((QUASISTATIC_SHIFT[p] for p in kinds), default=1.0)
    ax.set_xlim(qx / left / 1.6, (max(speeds) if speeds else 0.1) * 1.6)
    for p, text in (("quasistatic checked", "stability\ntest"), ("quasistatic plain", "plain\nL-BFGS")):
        if p in kinds:
            ax.text(
                qx / QUASISTATIC_SHIFT[p],
                0.01,
                text,
                ha="center",
                va="bottom",
                fontsize=7,
                color="0.4",
                transform=ax.get_xaxis_transform(),
            )
    ax.text(
        qx,
        0.01,
        "quasistatic\n(v -> 0)",
        ha="center",
        va="bottom",
        fontsize=8,
        transform=ax.get_xaxis_transform(),
    )
    ax.set_xlabel(
        r"$|v|$ ($\sigma/\tau$)"
        "\nsquares: quasistatic (stars: with the stability test; open: plain L-BFGS);"
        " open diamonds: adaptive at its top speed",
        fontsize=8,
    )
    ax.set_ylabel(r"onset: first frame showing the mode, $L/L_0$")
    ax.set_title(f"{name}: mode onsets against the rate\n{STUDY_ORDER[kind]}", fontsize=9)
    ax.legend(frameon=False, fontsize=8, loc="center left", bbox_to_anchor=(1.0, 0.5))
    fig.savefig(path, dpi=110)
    plt.close(fig)


def curves_figure(name: str, runs: pd.DataFrame, reports: dict, path: Path) -> None:
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4), constrained_layout=True)
    for _, info in runs.iterrows():
        rep = reports[info["run"]]
        p = info["protocol"]
        lab = p if p.startswith("quasistatic") else f"{p} {info['v']:g}"
        lab += f" s{info['seed']}"
        ls = {"steady": "-", "adaptive": "--", "quasistatic": ":", "quasistatic plain": "-."}.get(
            p, (0, (1, 3))
        )
        lw = 1.6 if p.startswith("quasistatic") else 0.8
        a.plot(rep["L_over_L0"], rep["F_wall"], ls=ls, lw=lw, label=lab)
        b.plot(rep["L_over_L0"], rep["E_stretch"] + rep["E_bend"], ls=ls, lw=lw, label=lab)
    for ax, y in ((a, r"$F$ on the moving wall ($\epsilon/\sigma$)"), (b, r"$E_s + E_b$ ($\epsilon$)")):
        ax.invert_xaxis()
        ax.set_xlabel(r"$L/L_0$")
        ax.set_ylabel(y)
    b.set_yscale("log")
    a.legend(frameon=False, fontsize=7, ncol=2)
    a.set_title(f"{name}: F(L)", fontsize=9)
    b.set_title(f"{name}: shell energy E(L)", fontsize=9)
    fig.savefig(path, dpi=100)
    plt.close(fig)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("out")
    p.add_argument("sweeps", nargs="+", metavar="NAME=SWEEP_DIR")
    p.add_argument("--no-shells", action="store_true")
    args = p.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    all_runs, all_modes = [], []
    for item in args.sweeps:
        name, _, d = item.partition("=")
        runs, tables, reports = [], [], {}
        folders = [run for part in d.split(",") for run in sorted(Path(part).iterdir())]
        for run in folders:
            status = run / "status.json"
            if not status.exists():
                continue
            if json.loads(status.read_text())["status"] != "finished":
                print(f"{name}: {run.name} not finished, skipped")
                continue
            info, on, modes, report = one_run(run)
            scene = load_scene(run / "scene.toml")
            kind = shell_kind(scene)
            info["shell"] = name
            on.insert(0, "run", run.name)
            on.insert(0, "shell", name)
            for k in ("protocol", "v", "seed", "core_friction"):
                on[k] = info[k]
            runs.append(info)
            tables.append(on)
            reports[run.name] = report
            if not args.no_shells and info["seed"] == 1:
                shells_at_onsets(
                    run,
                    modes,
                    out
                    / f"{name}_{run_label(scene, info['protocol'])}_shells.png".replace(" ", "_").replace(
                        "=", ""
                    ),
                )
        runs = pd.DataFrame(runs).sort_values(["protocol", "v", "seed"], ascending=[False, True, True])
        table = pd.concat(tables, ignore_index=True)
        onsets_figure(name, kind, runs, table, out / f"{name}_onsets.png")
        curves_figure(name, runs, reports, out / f"{name}_curves.png")
        all_runs.append(runs)
        all_modes.append(table)
    pd.concat(all_runs).to_csv(out / "runs.csv", index=False, float_format="%.6g")
    pd.concat(all_modes).to_csv(out / "ladder.csv", index=False, float_format="%.6g")


if __name__ == "__main__":
    main()
