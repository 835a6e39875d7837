"""Where a thick shell leaves its straight branch, run by run (docs/results.md, the rate ladder): the
centre line's largest distance from the axis at each frame against L/L0, and the stability test's
lowest Ritz value at each row of the runs that have one (walls.stability_check), with the converged
eigenvalues of the straight state (``scripts/relaxation_checks.py saddle``) beside them.

    python scripts/bifurcation_figure.py OUT.png LABEL=RUN_DIR [LABEL=RUN_DIR ...] \\
        [--converged 0.9799:0.686,0.9779:0.272] [--from 0.99 --to 0.95]

The centre line is each ring's centroid (x, y); its largest distance from the axis is the column
bend's amplitude (sigma).  Reads the run folders only.  Reduced LJ units.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import mdtraj as md  # noqa: E402
import pandas as pd  # noqa: E402

from omm_coreshell import build_system  # noqa: E402
from omm_coreshell.model.scene import load_scene  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from relaxation_checks import centre_line_offset  # noqa: E402


def centre_line(run: Path) -> pd.DataFrame:
    """L/L0 and the centre line's largest distance from the axis at each frame of a run folder."""
    for name in ("scene.toml", "report.csv", "trajectory.dcd", "topology.pdb"):
        if not (run / name).is_file():
            sys.exit(f"bifurcation_figure: {run} has no {name}: not a run folder with frames")
    scene = load_scene(run / "scene.toml")
    built = build_system(scene)
    report = pd.read_csv(run / "report.csv")
    framed = report[(report["step"] % scene.run.trajectory_interval == 0) & (report["step"] > 0)]
    traj = md.load(str(run / "trajectory.dcd"), top=str(run / "topology.pdb"))
    n = min(len(framed), traj.n_frames)
    offset = [centre_line_offset(built, x) for x in traj.xyz[:n]]  # sigma: the DCD holds sigma as nm
    return pd.DataFrame({"L_over_L0": framed["L_over_L0"].values[:n], "offset": offset})


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("out")
    p.add_argument("runs", nargs="+", help="LABEL=RUN_DIR")
    p.add_argument("--converged", default="", help="L/L0:eigenvalue,... of the straight state")
    p.add_argument("--from", dest="hi", type=float, default=0.99)
    p.add_argument("--to", dest="lo", type=float, default=0.95)
    args = p.parse_args()
    fig, (a, b) = plt.subplots(2, 1, figsize=(8, 7), sharex=True, constrained_layout=True)
    checked = False
    for k, item in enumerate(args.runs):
        if "=" not in item:
            sys.exit(f"bifurcation_figure: {item!r} is not LABEL=RUN_DIR")
        label, folder = item.split("=", 1)
        run = Path(folder)
        c = centre_line(run)
        c = c[(c["L_over_L0"] <= args.hi) & (c["L_over_L0"] >= args.lo)]
        a.semilogy(c["L_over_L0"], c["offset"], ".-", ms=3, lw=0.9, color=f"C{k}", label=label)
        report = pd.read_csv(run / "report.csv")
        if "curvature" in report.columns:
            checked = True
            r = report[(report["L_over_L0"] <= args.hi) & (report["L_over_L0"] >= args.lo)]
            b.plot(
                r["L_over_L0"],
                r["curvature"],
                ".",
                ms=3,
                color=f"C{k}",
                label=f"{label}: the test",
            )
            for x in r.loc[r["departed"] == 1, "L_over_L0"]:
                a.axvline(x, color=f"C{k}", lw=0.7, ls=":")
                b.axvline(x, color=f"C{k}", lw=0.7, ls=":")
    if args.converged:
        pts = [tuple(map(float, s.split(":"))) for s in args.converged.split(",")]
        b.plot(*zip(*pts), "kx", ms=7, label="straight state, converged (300 iterations)")
    a.set_ylabel(r"centre line off the axis ($\sigma$)")
    a.legend(frameon=False, fontsize=8)
    a.set_title(
        "the column bend: where each run leaves the straight branch (dotted: a departure)",
        fontsize=9,
    )
    b.axhline(0, color="0.5", lw=0.8)
    b.set_ylabel(r"lowest Ritz value ($\epsilon/\sigma^2$)")
    b.set_xlabel(r"$L/L_0$")
    if checked or args.converged:
        b.legend(frameon=False, fontsize=8)
    b.set_ylim(-2, 3)
    a.invert_xaxis()
    fig.savefig(args.out, dpi=110)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
