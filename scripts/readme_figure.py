"""The README's picture: the demo run's shell unrolled at three lengths.

    python scripts/readme_figure.py RUN_DIR [--out docs/images/demo.png]

RUN_DIR is a finished run of systems/demo.toml (the README's first command makes runs/demo).
"""

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import mdtraj as md
import numpy as np

from omm_coreshell import load_scene


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("run_dir")
    p.add_argument("--out", default="docs/images/demo.png")
    p.add_argument("--at", type=float, nargs="+", default=[0.97, 0.95, 0.90], help="L/L0 of the panels")
    args = p.parse_args(argv)
    run = Path(args.run_dir)
    scene = load_scene(run / "scene.toml")
    traj = md.load(run / "trajectory.dcd", top=run / "topology.pdb")
    dt_frame = scene.run.trajectory_interval * scene.dynamics.dt
    L_over_L0 = 1 + scene.walls.v * dt_frame * np.arange(1, traj.n_frames + 1) / scene.shell.length
    fig, axes = plt.subplots(
        1, len(args.at), figsize=(3.2 * len(args.at), 4.2), sharey=True, constrained_layout=True
    )
    for ax, at in zip(axes, args.at):
        k = int(np.argmin(np.abs(L_over_L0 - at)))
        x = traj.xyz[k]
        radial = np.hypot(x[:, 0], x[:, 1]) - scene.shell.R0
        sc = ax.scatter(np.arctan2(x[:, 1], x[:, 0]), x[:, 2], c=radial, s=5, cmap="RdBu_r", vmin=-1, vmax=1)
        ax.set_title(f"L/L0 = {L_over_L0[k]:.3f}")
        ax.set_xlabel("azimuth (rad)")
    axes[0].set_ylabel("z (sigma)")
    fig.colorbar(sc, ax=axes, label="r - R0 (sigma)", shrink=0.8)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=110)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
