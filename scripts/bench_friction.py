"""What Coulomb friction (core.friction, walls.friction) costs per step.

    python scripts/bench_friction.py [--sizes 7308,43974] [--steps 300] [--repeats 3] [--threads 1]

For each size, interleaved over the repeats (paired: off and on one after the other), on the CPU
platform:
- the default System (the benchmark shell of bench_throughput.py, compiled forces and
  ShellIntegrator) at the built shell, friction off and on (core 0.3, walls 0.3): no bead is in
  contact, so this is the price of the contact tests alone;
- the integrator with the core force only, every bead on the core's surface inside its range (each
  bead in contact at every step, the worst case): friction off and on (core 0.3).
Prints wall and CPU ms per step (median), the on/off ratio, and the load average before and after.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
import openmm
from bench_throughput import shell_scene

from omm_coreshell import build_system, replace
from omm_coreshell.model import plugin
from omm_coreshell.run.platform import kelvin, make_integrator

FRICTION = {"core.friction": 0.3, "walls.friction": 0.3}


def _time(ctx: openmm.Context, steps: int) -> tuple[float, float]:
    """(wall, CPU) ms per step over ``steps`` steps after a warm-up of 20."""
    ctx.getIntegrator().step(20)
    wall, cpu = time.perf_counter(), time.process_time()
    ctx.getIntegrator().step(steps)
    return (time.perf_counter() - wall) / steps * 1e3, (time.process_time() - cpu) / steps * 1e3


def _core_only(built):
    """A System with the core force only, and positions on the core inside its range."""
    scene = built.scene
    system = openmm.System()
    n = built.system.getNumParticles()
    for _ in range(n):
        system.addParticle(scene.dynamics.mass)
    c = scene.core
    params = {"core_radius": c.R_in, "core_eps": c.epsilon, "core_sigma": c.sigma}
    system.addForce(plugin.make_force("core", np.arange(n)[:, None], parameters=params))
    x = built.positions.copy()
    rho = np.hypot(x[:, 0], x[:, 1])
    x[:, :2] *= ((c.R_in + 0.9 * c.sigma) / rho)[:, None]  # inside the range 1.12 sigma
    return system, x


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", default="7308,43974", help="bead counts (default %(default)s)")
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args(argv)
    print(f"load average {' '.join(f'{x:.2f}' for x in os.getloadavg())} on {os.cpu_count()} cores")
    props = {"Threads": str(args.threads)}
    platform = openmm.Platform.getPlatformByName("CPU")
    for n in (int(s) for s in args.sizes.split(",")):
        off = shell_scene(n)
        on = replace(off, **FRICTION)
        core_on = replace(off, **{"core.friction": 0.3})  # (that System has no walls)
        built = build_system(off)
        core_system, on_core = _core_only(built)
        cases = {
            ("default System, no contact", "off"): (built.system, off, built.positions),
            ("default System, no contact", "on"): (built.system, on, built.positions),
            ("core force only, all in contact", "off"): (core_system, off, on_core),
            ("core force only, all in contact", "on"): (core_system, core_on, on_core),
        }
        runs: dict = {}
        for _ in range(args.repeats):
            for key, (system, scene, x) in cases.items():
                ctx = openmm.Context(system, make_integrator(scene), platform, props)
                ctx.setPositions(x)
                ctx.setVelocitiesToTemperature(kelvin(scene.dynamics.temperature), 1)
                runs.setdefault(key, []).append(_time(ctx, args.steps))
                del ctx
        print(
            f"\n{built.lattice.n_beads} beads, {args.threads} thread(s), {args.steps} steps x "
            f"{args.repeats} repeats (median):"
        )
        print(f"{'':34s} {'friction':>8s} {'wall ms/step':>12s} {'CPU ms/step':>11s} {'on/off':>7s}")
        for what in dict.fromkeys(k[0] for k in cases):
            base = np.median([w for w, _ in runs[what, "off"]])
            for state in ("off", "on"):
                w = np.median([w for w, _ in runs[what, state]])
                c = np.median([c for _, c in runs[what, state]])
                ratio = f"{w / base:7.3f}" if state == "on" else ""
                print(f"{what:34s} {state:>8s} {w:12.3f} {c:11.3f} {ratio}")
    print(f"\nload average {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
