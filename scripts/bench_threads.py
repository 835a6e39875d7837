"""Does a step gain from a second thread on this machine?

    python scripts/bench_threads.py [--sizes 7308,200000] [--steps 300] [--repeats 3]

For each size, interleaved over the repeats, on the CPU platform at Threads = 1 and 2: OpenMM's
LangevinMiddleIntegrator alone and the package's ShellIntegrator alone (a System of free
particles, no force), and the package's default System (the benchmark shell of
bench_throughput.py, run.forces = "auto": compiled forces and ShellIntegrator).  Prints wall and
CPU ms per step (median), the 2-thread/1-thread speed ratio, and the load average.  A ratio below
1 means the second thread costs more than it gives (LangevinMiddleIntegrator's CPU kernel: its
threads write one cache line for every random number, see plugin/openmmapi/include/ShellIntegrator.h).
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
import openmm
from bench_throughput import shell_scene

from omm_coreshell import build_system, replace
from omm_coreshell.run.platform import kelvin, make_integrator


def _context(system, scene, positions, threads: int) -> openmm.Context:
    ctx = openmm.Context(
        system, make_integrator(scene), openmm.Platform.getPlatformByName("CPU"), {"Threads": str(threads)}
    )
    ctx.setPositions(positions)
    ctx.setVelocitiesToTemperature(kelvin(scene.dynamics.temperature), 1)
    return ctx


def _time(ctx: openmm.Context, steps: int) -> tuple[float, float]:
    """(wall, CPU) ms per step over ``steps`` steps after a warm-up of 20."""
    ctx.getIntegrator().step(20)
    wall, cpu = time.perf_counter(), time.process_time()
    ctx.getIntegrator().step(steps)
    return (time.perf_counter() - wall) / steps * 1e3, (time.process_time() - cpu) / steps * 1e3


#: (label, run.forces of the integrator's scene, on free particles?) of each timing: run.forces =
#: "custom" gives OpenMM's LangevinMiddleIntegrator, "auto" the ShellIntegrator.
CASES = (
    ("LangevinMiddleIntegrator alone", "custom", True),
    ("ShellIntegrator alone", "auto", True),
    ("default System (ShellIntegrator)", "auto", False),
)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", default="7308,43974", help="bead counts (default %(default)s)")
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args(argv)
    print(f"load average {' '.join(f'{x:.2f}' for x in os.getloadavg())} on {os.cpu_count()} cores")
    for n in (int(s) for s in args.sizes.split(",")):
        scene = shell_scene(n)
        built = build_system(scene)
        free = openmm.System()
        for _ in range(built.system.getNumParticles()):
            free.addParticle(scene.dynamics.mass)
        runs: dict = {}
        for _ in range(args.repeats):
            for what, forces, alone in CASES:
                system = free if alone else built.system
                for threads in (1, 2):
                    ctx = _context(system, replace(scene, **{"run.forces": forces}), built.positions, threads)
                    runs.setdefault((what, threads), []).append(_time(ctx, args.steps))
                    del ctx
        print(f"\n{built.lattice.n_beads} beads, {args.steps} steps x {args.repeats} repeats (median):")
        print(f"{'':34s} {'threads':>7s} {'wall ms/step':>12s} {'CPU ms/step':>11s} {'2T/1T speed':>11s}")
        for what, _, _ in CASES:
            one = np.median([w for w, _ in runs[what, 1]])
            for threads in (1, 2):
                w = np.median([w for w, _ in runs[what, threads]])
                c = np.median([c for _, c in runs[what, threads]])
                ratio = f"{one / w:11.2f}" if threads == 2 else ""
                print(f"{what:34s} {threads:7d} {w:12.3f} {c:11.3f} {ratio}")
    print(f"\nload average {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
