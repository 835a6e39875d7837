"""Scaling with the bead count: builder time, Context creation, cost per bead-step and peak memory.

Each size runs in its own child process (so that its peak resident memory, ru_maxrss, is its own):
the benchmark shell of bench_throughput.py (R0 = 10, softening, excluded volume, core, walls,
Langevin) with about N beads is built (``build_system``: lattice, forces, topology), a Context is made
on the platform, and ``--steps`` steps are timed after 10 warm-up steps.  The table gives seconds
per bead-step; linear scaling means that column stays flat.

    python scripts/bench_scaling.py                          # 1e3, 1e4, 1e5 beads (a few minutes)
    python scripts/bench_scaling.py --sizes 1000,10000,100000,300000,1000000 --steps 20
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def child(n: int, steps: int, platform: str, threads: int | None) -> dict:
    import openmm

    sys.path.insert(0, str(HERE))
    from bench_throughput import shell_scene

    from omm_coreshell import build_system
    from omm_coreshell.run.platform import kelvin, make_integrator

    scene = shell_scene(n)
    t = time.perf_counter()
    built = build_system(scene)
    build_s = time.perf_counter() - t
    rss_build = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    props = {"Threads": str(threads)} if threads and platform == "CPU" else {}
    t = time.perf_counter()
    ctx = openmm.Context(
        built.system, make_integrator(scene), openmm.Platform.getPlatformByName(platform), props
    )
    ctx.setPositions(built.positions)
    ctx.setVelocitiesToTemperature(kelvin(scene.dynamics.temperature), 1)
    ctx.getState(getEnergy=True)
    context_s = time.perf_counter() - t
    integ = ctx.getIntegrator()
    integ.step(10)
    ctx.getState(getPositions=True)
    t = time.perf_counter()
    integ.step(steps)
    ctx.getState(getPositions=True)
    step_s = (time.perf_counter() - t) / steps
    nb = built.lattice.n_beads
    return {
        "n_beads": nb,
        "build_s": build_s,
        "build_us_per_bead": build_s / nb * 1e6,
        "context_s": context_s,
        "s_per_step": step_s,
        "ns_per_bead_step": step_s / nb * 1e9,
        "steps_per_s": 1 / step_s,
        "rss_after_build_MB": rss_build,
        "peak_rss_MB": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        "peak_bytes_per_bead": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024 / nb,
    }


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", default="1000,10000,100000")
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--platform", default="CPU")
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--csv", default="out/bench_scaling.csv")
    ap.add_argument("--child", type=int, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        print(json.dumps(child(args.child, args.steps, args.platform, args.threads)))
        return
    rows = []
    cols = [
        "n_beads",
        "build_s",
        "build_us_per_bead",
        "context_s",
        "steps_per_s",
        "ns_per_bead_step",
        "peak_rss_MB",
        "peak_bytes_per_bead",
    ]
    print(" ".join(f"{c:>18s}" for c in cols), flush=True)
    for n in [int(float(s)) for s in args.sizes.split(",")]:
        steps = max(5, min(args.steps, int(args.steps * 1e4 / n) if n > 1e4 else args.steps))
        cmd = [
            sys.executable,
            __file__,
            "--child",
            str(n),
            "--steps",
            str(steps),
            "--platform",
            args.platform,
        ]
        if args.threads:
            cmd += ["--threads", str(args.threads)]
        p = subprocess.run(cmd, capture_output=True, text=True)
        if p.returncode != 0:
            print(f"{n}: failed: {p.stderr.strip().splitlines()[-1] if p.stderr.strip() else p.returncode}")
            continue
        row = json.loads(p.stdout.strip().splitlines()[-1])
        rows.append(row)
        print(" ".join(f"{row[c]:18.4g}" for c in cols), flush=True)
    if len(rows) >= 2:
        a, b = rows[0], rows[-1]
        ratio = b["ns_per_bead_step"] / a["ns_per_bead_step"]
        print(
            f"cost per bead-step from {a['n_beads']} to {b['n_beads']} beads changes by x{ratio:.2f}; "
            f"builder time per bead by x{b['build_us_per_bead'] / a['build_us_per_bead']:.2f}"
        )
    out = Path(args.csv)
    out.parent.mkdir(parents=True, exist_ok=True)
    with open(out, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    print(f"wrote {out}; load average {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
