"""The shell of a run at chosen L/L0, side by side: what a person sees as the compression goes on
(docs/results.md, "The full-size thick shell in the slow limit").

    python scripts/shell_sequence.py RUN_DIR OUT.png --at 1 0.967 0.957 0.853 0.814 0.79 0.7 0.6 0.5

For each L/L0 asked for, the frame nearest it: on top, every bead's radius against its height (the
meridian section of the whole shell, all azimuths at once, in grey) and four meridians of the
lattice at 0, 90, 180 and 270 degrees, bead by bead up the shell (a fold shows as a loop; the core
is shaded); below, the radial displacement r - R0 on the unrolled lattice (azimuth across, the bead's
ring up: material coordinates, so a fold's layers are the rows they came from), on one colour scale.
Reads the run folder only.  Reduced LJ units.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from omm_coreshell.analysis.pipeline import iter_frames  # noqa: E402
from omm_coreshell.analysis.shape import lattice_coordinates  # noqa: E402
from omm_coreshell.model.forces import lattice_of  # noqa: E402
from omm_coreshell.model.scene import load_scene  # noqa: E402
from omm_coreshell.run.integrity import read_report  # noqa: E402
from omm_coreshell.run.wall_track import report_track  # noqa: E402


def frames_nearest(run: Path, at: list[float]) -> list[tuple[float, np.ndarray]]:
    """(L/L0, positions) of the frame nearest each L/L0 in ``at`` (each frame once)."""
    scene = load_scene(run / "scene.toml")
    L_of = report_track(scene, read_report(run))
    # one pass over the frames: each asked L/L0 keeps the nearest frame seen so far
    best: dict[int, tuple[float, float, np.ndarray]] = {}
    for _, step, x in iter_frames(run):
        L = L_of(step)
        for i, a in enumerate(at):
            if i not in best or abs(L - a) < best[i][0]:
                best[i] = (abs(L - a), L, x.copy())
    return [(best[i][1], best[i][2]) for i in sorted(best)]


def draw(run: Path, at: list[float], out: Path) -> None:
    scene = load_scene(run / "scene.toml")
    lat = lattice_of(scene)
    sh = scene.shell
    R_in = scene.core.R_in if scene.core is not None else None
    center = (0.0, 0.0) if R_in is not None else "centroid"
    picked = frames_nearest(run, at)
    n = len(picked)
    fig, axes = plt.subplots(2, n, figsize=(1.55 * n + 0.9, 7.2), sharey="row", layout="constrained")
    axes = np.asarray(axes).reshape(2, n)
    shapes = [lattice_coordinates(x, lat, center=center) for _, x in picked]
    lim = max(float(np.percentile(np.abs(s.w), 99.5)) for s in shapes)
    image = None
    for j, ((L, _), s) in enumerate(zip(picked, shapes)):
        top, bottom = axes[0, j], axes[1, j]
        top.scatter(s.r.ravel(), s.z.ravel(), s=0.3, c="0.6", alpha=0.3, linewidths=0, rasterized=True)
        for q, color in zip(
            range(4), ("C3", "C1", "C2", "C4")
        ):  # four meridians, bead by bead up the lattice
            j = q * s.r.shape[1] // 4
            top.plot(s.r[:, j], s.z[:, j], color=color, lw=0.6)
        top.axvline(sh.R0, color="C0", lw=0.6, ls="--")
        if R_in is not None:
            top.axvspan(0, R_in, color="0.85", lw=0)
        top.set_xlim((R_in or sh.R0) - 3.0 * sh.thickness - 1.0, sh.R0 + 4.0 * sh.thickness + 2.0)
        top.set_title(f"L/L0 = {L:.3f}", fontsize=9)
        top.set_xlabel(r"$r$ ($\sigma$)", fontsize=8)
        phi = np.degrees(np.linspace(0.0, 2.0 * np.pi, s.w.shape[1], endpoint=False))
        image = bottom.pcolormesh(
            phi,
            np.arange(s.w.shape[0]) * lat.ring_spacing,
            s.w,
            cmap="RdBu_r",
            vmin=-lim,
            vmax=lim,
            shading="auto",
            rasterized=True,
        )
        bottom.set_xticks([0, 180, 360])
        bottom.set_xlabel("azimuth (deg)", fontsize=8)
        for ax in (top, bottom):
            ax.tick_params(labelsize=7)
    axes[0, 0].set_ylabel(r"$z$ ($\sigma$)")
    axes[1, 0].set_ylabel(r"height on the built shell ($\sigma$)")
    fig.colorbar(image, ax=axes[1, :].tolist(), shrink=0.9, label=r"$r - R_0$ ($\sigma$)")
    fig.suptitle(
        f"{run.name}: R0 = {sh.R0:g}, t = {sh.thickness:g}, L0 = {lat.length:.4g}"
        + (f", R_in = {R_in:g}" if R_in is not None else "")
        + f", {scene.walls.mode if scene.walls is not None else 'no walls'}: "
        "top, every bead's r against z and four meridians; bottom, r - R0 on the unrolled lattice",
        fontsize=9,
    )
    fig.savefig(out, dpi=110, bbox_inches="tight")
    plt.close(fig)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("run")
    p.add_argument("out")
    p.add_argument("--at", type=float, nargs="+", required=True, help="the L/L0 to draw (nearest frames)")
    args = p.parse_args()
    run = Path(args.run)
    for name in ("scene.toml", "report.csv", "topology.pdb", "trajectory.dcd"):
        if not (run / name).is_file():
            sys.exit(f"shell_sequence: {run} has no {name}: not a run folder")
    bad = [a for a in args.at if not 0.0 < a <= 1.0]
    if bad:
        sys.exit(f"shell_sequence: --at must lie in (0, 1], got {bad}")
    draw(run, args.at, Path(args.out))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
