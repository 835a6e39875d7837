"""Figures and tables of the friction experiments (issue 21; docs/results.md, "Friction with the
core"): (a) the plastic force curve at several core.friction, with the number of beads in contact with
the core and the axial friction force; (b) the releases of those compressions; (c) the mode order with
and without friction.

    python scripts/friction_figures.py OUT --force SWEEP_DIR [--releases DIR] [--modes NAME=RUN_DIR ...]

``--force``: the sweep folder of systems/sweeps/friction_plastic.toml (points of shell.plasticity x
core.friction).  ``--releases``: a folder of release folders, each named ``<point>_<at>`` (made by
``omm-coreshell release POINT --at AT --time 40 --out DIR/<point>_<AT>``).  ``--modes``: more run
folders whose mode order goes into ``modes.csv`` (the thick shells).  Runs are analysed in place
once (modes.csv, transitions.csv).  OUT gets ``force.png``, ``force.csv``, ``releases.png``,
``releases.csv``, ``release_shapes.png``, ``modes.csv``.  Reduced LJ units.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from similar_figures import mode_order  # noqa: E402

from omm_coreshell.analysis.pipeline import analyze_run, iter_frames  # noqa: E402
from omm_coreshell.analysis.plot import plot_shell  # noqa: E402
from omm_coreshell.model.forces import lattice_of  # noqa: E402
from omm_coreshell.model.scene import load_scene  # noqa: E402

CUT = 2.0 ** (1.0 / 6.0)  # the core's WCA range, in units of core.sigma


def finished(run: Path) -> bool:
    s = run / "status.json"
    return s.exists() and json.loads(s.read_text())["status"] == "finished"


def contacts(run: Path) -> pd.DataFrame:
    """Per frame: its step, the beads within the core's range (r - R_in < 2^(1/6) core.sigma) and the
    sum of their normal forces on the core (the core force's formula, its WCA at d = r - R_in)."""
    scene = load_scene(run / "scene.toml")
    c = scene.core
    rows = []
    for _, step, x in iter_frames(run):
        d = np.hypot(x[:, 0], x[:, 1]) - c.R_in
        d = d[d < CUT * c.sigma]
        q = (c.sigma / d) ** 6
        rows.append(
            {"step": step, "contacts": len(d), "normal": float((24 * c.epsilon * q * (2 * q - 1) / d).sum())}
        )
    return pd.DataFrame(rows)


def modes_of(run: Path) -> pd.DataFrame:
    return (
        pd.read_csv(run / "modes.csv") if (run / "modes.csv").exists() else analyze_run(run, pictures=False)
    )


def onsets(run: Path, name: str) -> pd.DataFrame:
    scene = load_scene(run / "scene.toml")
    m = modes_of(run)
    on = mode_order(m, scene.shell.length)
    on.insert(0, "run", name)
    on.insert(1, "core_friction", scene.core.friction)
    on.insert(2, "wall_friction", scene.walls.friction)
    on.insert(3, "plasticity", scene.shell.plasticity)
    on.insert(4, "seed", scene.dynamics.seed)
    return on


def slope(x: np.ndarray, y: np.ndarray) -> float:
    """Least-squares slope of y against x."""
    return float(np.polyfit(x, y, 1)[0]) if len(x) > 2 else np.nan


def force_part(sweep: Path, out: Path) -> tuple[pd.DataFrame, list]:
    rows, curves, mode_tables = [], [], []
    for run in sorted(sweep.iterdir()):
        if not finished(run):
            continue
        scene = load_scene(run / "scene.toml")
        rep = pd.read_csv(run / "report.csv")
        mu, plast = scene.core.friction, scene.shell.plasticity
        dL = scene.shell.length - rep["L"].to_numpy(float)
        F = rep["F_wall"].to_numpy(float)
        Ff = rep["F_friction_core"].to_numpy(float) if "F_friction_core" in rep else np.zeros_like(F)
        W = rep["W_friction"].to_numpy(float) if "W_friction" in rep else np.zeros_like(F)
        c = contacts(run)
        c["dL"] = np.interp(c["step"], rep["step"], dL)
        name = f"{plast} mu={mu:g}"
        on = onsets(run, name)
        mode_tables.append(on)
        tr = pd.read_csv(run / "transitions.csv")
        jumps = tr[tr["kind"] == "jump_F"]
        post = dL >= 0.25 * dL[-1]  # past the first buckling (at L0 - L ~ 0.5-1), to the end
        late = dL >= 0.8 * dL[-1]
        # the shell's axial balance: F_wall (on the moving wall) against F_wall_fixed plus the core's
        # axial friction on the shell, averaged over the last fifth of the travel
        balance = np.mean(F[late] - rep["F_wall_fixed"].to_numpy(float)[late] - Ff[late])
        rows.append(
            {
                "point": run.name,
                "plasticity": plast,
                "core_friction": mu,
                "F_first_jump": float(F[: int(np.argmax(dL > 1.0))].max()),
                "F_max": float(F.max()),
                "dF_d(L0-L)_after_buckling": slope(dL[post], F[post]),
                "F_mean_last_fifth": float(F[late].mean()),
                "F_friction_core_mean_last_fifth": float(Ff[late].mean()),
                "friction_share_last_fifth": float(Ff[late].mean() / F[late].mean()),
                "balance_residual_last_fifth": float(balance),
                "contacts_at_end": int(c["contacts"].iloc[-1]),
                "normal_force_on_core_at_end": float(c["normal"].iloc[-1]),
                "contacts_per_sigma": slope(c["dL"].to_numpy(), c["contacts"].to_numpy(float)),
                "W_friction_end": float(W[-1]),
                "first_jump_L_over_L0": float(jumps["L_over_L0"].iloc[0]) if len(jumps) else np.nan,
                "modes": " > ".join(
                    f"{m} ({x:.3f}, {s})" for m, x, s in zip(on["mode"], on["L_first"], on["starts_at"])
                ),
            }
        )
        curves.append((plast, mu, dL, F, Ff, c))
    table = pd.DataFrame(rows).sort_values(["plasticity", "core_friction"], ascending=[False, True])
    table.to_csv(out / "force.csv", index=False, float_format="%.6g")
    curves.sort(key=lambda c: (c[0], c[1]))
    plasts = sorted({c[0] for c in curves}, reverse=True)
    fig, axes = plt.subplots(
        4, len(plasts), figsize=(5.5 * len(plasts), 11.5), sharex=True, squeeze=False, constrained_layout=True
    )
    mus = sorted({c[1] for c in curves})
    colors = dict(zip(mus, plt.cm.viridis(np.linspace(0, 0.85, len(mus)))))
    for j, pl in enumerate(plasts):
        for plast, mu, dL, F, Ff, c in curves:
            if plast != pl:
                continue
            axes[0, j].plot(dL, F, lw=0.8, color=colors[mu], label=f"mu = {mu:g}")
            axes[1, j].plot(dL, Ff, lw=0.8, color=colors[mu])
            if mu > 0:
                axes[1, j].plot(c["dL"], mu * c["normal"], lw=0.8, ls="--", color=colors[mu])
            axes[2, j].plot(c["dL"], c["contacts"], lw=1.0, color=colors[mu])
            axes[3, j].plot(c["dL"], c["normal"], lw=1.0, color=colors[mu])
        axes[0, j].set_title(f"{'elastic' if pl == 'none' else pl}: force on the moving wall", fontsize=9)
        axes[1, j].set_title("core friction on the shell, axial (dashed: mu x normal force)", fontsize=9)
        axes[2, j].set_title("beads in contact with the core", fontsize=9)
        axes[3, j].set_title("the shell's normal force on the core, summed", fontsize=9)
        axes[0, j].legend(frameon=False, fontsize=8)
        axes[0, j].set_ylabel(r"$F$ ($\epsilon/\sigma$)")
        axes[1, j].set_ylabel(r"$F_\mathrm{friction,core}$ ($\epsilon/\sigma$)")
        axes[2, j].set_ylabel("contacts")
        axes[3, j].set_ylabel(r"$\sum N$ ($\epsilon/\sigma$)")
        axes[3, j].set_xlabel(r"$L_0 - L$ ($\sigma$)")
    fig.savefig(out / "force.png", dpi=100)
    plt.close(fig)
    return table, mode_tables


def release_part(rel: Path, sweep: Path, out: Path) -> pd.DataFrame:
    rows, series = [], []
    for r in sorted(rel.iterdir()):
        if not finished(r):
            continue
        point, _, at = r.name.rpartition("_")
        scene = load_scene(sweep / point / "scene.toml")
        rep = pd.read_csv(r / "report.csv")
        E = rep["E_total"].to_numpy(float)
        t = rep["t_release"].to_numpy(float)
        e = E / E[0]
        tail = t >= t[-1] - 5.0
        L_rel = float(rep["L_shell"].iloc[0])  # the shell's own length (the free shell may drift up)
        L0 = scene.shell.length
        fit = pd.read_csv(r / "relax.csv").iloc[0] if (r / "relax.csv").exists() else {}
        rows.append(
            {
                "release": r.name,
                "plasticity": scene.shell.plasticity,
                "core_friction": scene.core.friction,
                "at": float(at),
                "E_over_E0_last_5_tau": float(e[tail].mean()),
                "E_over_E0_slope_last_5_tau": slope(t[tail], e[tail]),
                "length_recovered": float((rep["L_shell"].iloc[-1] - L_rel) / (L0 - L_rel)),
                "tau_fit": float(fit.get("tau", np.nan)) if len(fit) else np.nan,
                "E_min_fit": float(fit.get("e_min", np.nan)) if len(fit) else np.nan,
                "W_friction_during_release": float(rep["W_friction"].iloc[-1] - rep["W_friction"].iloc[0])
                if "W_friction" in rep
                else 0.0,
            }
        )
        series.append((scene.shell.plasticity, scene.core.friction, float(at), t, e, r))
    table = pd.DataFrame(rows).sort_values(
        ["plasticity", "at", "core_friction"], ascending=[False, False, True]
    )
    table.to_csv(out / "releases.csv", index=False, float_format="%.6g")
    keys = sorted({(s[0], s[2]) for s in series}, key=lambda k: (k[0] != "none", -k[1]))
    mus = sorted({s[1] for s in series})
    colors = dict(zip(mus, plt.cm.viridis(np.linspace(0, 0.85, len(mus)))))
    fig, axes = plt.subplots(
        1, len(keys), figsize=(4.2 * len(keys), 3.6), squeeze=False, constrained_layout=True
    )
    for ax, key in zip(axes[0], keys):
        for plast, mu, at, t, e, _ in series:
            if (plast, at) == key:
                ax.plot(t, e, lw=1.0, color=colors[mu], label=f"mu = {mu:g}")
        ax.set_yscale("log")
        ax.set_title(
            f"{'elastic' if key[0] == 'none' else key[0]}, released at L/L0 = {key[1]:g}", fontsize=9
        )
        ax.set_xlabel(r"$t$ since the release ($\tau$)")
        ax.set_ylabel(r"$E_\mathrm{tot}/E_0$")
        ax.legend(frameon=False, fontsize=8)
    fig.savefig(out / "releases.png", dpi=100)
    plt.close(fig)
    # the shapes at the end of the releases at the deeper point: mu = 0, the largest, and any that kept
    # more than 1% of its energy
    deep = min(s[2] for s in series)
    pick = [s for s in series if s[2] == deep and (s[1] in (min(mus), max(mus)) or s[4][-1] > 0.01)]
    pick.sort(key=lambda s: (s[0] != "none", s[1]))
    imgs = []
    for plast, mu, at, t, e, r in pick:
        sc = load_scene(r / "scene.toml")
        lat = lattice_of(sc)
        last = None
        for _, step, x in iter_frames(r):
            last = x
        L_end = float(pd.read_csv(r / "report.csv")["L_shell"].iloc[-1])
        f = plot_shell(
            last,
            lat,
            title=f"{'elastic' if plast == 'none' else plast}, mu = {mu:g}: {t[-1]:.0f} tau after release "
            f"at {at:g}: E/E0 = {e[-1]:.4f}, L_shell/L0 = {L_end / sc.shell.length:.3f}",
            center="centroid",
        )
        f.canvas.draw()
        imgs.append(np.asarray(f.canvas.buffer_rgba()))
    if imgs:
        fig, axes = plt.subplots(len(imgs), 1, figsize=(10, 4.1 * len(imgs)), squeeze=False)
        for ax, img in zip(axes[:, 0], imgs):
            ax.imshow(img)
            ax.set_axis_off()
        fig.tight_layout(pad=0.2)
        fig.savefig(out / "release_shapes.png", dpi=55)
        plt.close(fig)
    return table


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("out")
    p.add_argument("--force", required=True, help="the friction_plastic sweep folder")
    p.add_argument("--releases", help="the folder of release folders")
    p.add_argument("--modes", nargs="*", default=[], metavar="NAME=RUN_DIR")
    args = p.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    _, tables = force_part(Path(args.force), out)
    for item in args.modes:
        name, _, d = item.partition("=")
        tables.append(onsets(Path(d), name))
    pd.concat(tables, ignore_index=True).to_csv(out / "modes.csv", index=False, float_format="%.6g")
    if args.releases:
        release_part(Path(args.releases), Path(args.force), out)


if __name__ == "__main__":
    main()
