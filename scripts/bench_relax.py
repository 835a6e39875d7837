"""How many force evaluations a relaxation takes: this package's L-BFGS (run/relax.py) with and
without its preconditioner (run/precondition.py), OpenMM's LocalEnergyMinimizer (stopped at the same
criterion by a tolerance cascade, its iterations counted by a MinimizationReporter) and FIRE (Bitzek
et al. 2006 with FIRE 2.0's half step back; numpy on the Context).

The state: a small free-ended shell (no excluded volume, T = 0) with its moving wall pushed in by
0.35 sigma (into contact) and by a further 0.1% of L0, relaxed to the largest bead force ``--tol`` and
a wall imbalance of tol sqrt(N).  Prints, per method and platform, force evaluations and seconds, with
the load average (timings on a shared machine move with it; the counts do not).

    .venv/bin/python scripts/bench_relax.py [--tol 1e-3] [--platform Reference] [--no-fire]

With ``--state DIR`` (a quasistatic run's folder: its scene.toml and state.xml, the last accepted
increment) it times the next increment instead, of ``--increment`` of L/L0, without and with the
preconditioner, on the CPU platform with one thread, at the scene's tolerance: the bent shells'
relaxations, where the preconditioner matters most.

    .venv/bin/python scripts/bench_relax.py --state runs/full_qs --increment 5e-4
"""

import argparse
import math
import os
import sys
import time
from pathlib import Path

import numpy as np
import openmm

from omm_coreshell import build_system, make_context, scene_from_dict
from omm_coreshell.run.precondition import shell_preconditioner
from omm_coreshell.run.relax import relax, residuals

sys.path.insert(0, str(Path(__file__).resolve().parent))
from relaxation_checks import last_increment  # noqa: E402


def shell(platform, R0=5.0, L0=16.0):
    scene = scene_from_dict(
        {
            "shell": {"R0": R0, "L0": L0, "t": 0.23, "excluded_volume": False},
            "walls": {"v": -0.05, "target": 0.95},
            "dynamics": {"temperature": 0.0},
            "run": {"platform": platform},
        }
    )
    built = build_system(scene)
    return built


def loaded(built, strain):
    ctx = make_context(built)
    ctx.setParameter("wall_moving_z", built.wall_z0[1] - 0.35 - strain * built.lattice.length)
    return ctx


def met(ctx, tol, n):
    f = ctx.getState(getForces=True).getForces(asNumpy=True)._value
    fmax, net = residuals(f)
    return fmax <= tol and net <= tol * math.sqrt(n), fmax, net


class Count(openmm.MinimizationReporter):
    def __init__(self):
        super().__init__()
        self.n = 0

    def report(self, iteration, x, grad, args):
        self.n += 1
        return False


def openmm_cascade(ctx, tol, n):
    """LocalEnergyMinimizer at tol, tol/10, ... until the largest force and the imbalance are met."""
    count, calls = Count(), 0
    for k in range(8):
        openmm.LocalEnergyMinimizer.minimize(ctx, tol * 10.0**-k, 0, count)
        calls += 1
        ok, fmax, net = met(ctx, tol, n)
        if ok:
            break
    return ok, count.n, calls, fmax, net


def fire(ctx, tol, n, max_steps=200_000):
    """FIRE on the Context: one force evaluation per step."""
    dt = ctx.getIntegrator().getStepSize()._value
    dt_max, alpha0, n_min, f_inc, f_dec, f_alpha = 10 * dt, 0.1, 5, 1.1, 0.5, 0.99
    alpha = alpha0
    x = ctx.getState(getPositions=True).getPositions(asNumpy=True)._value.copy()
    v = np.zeros_like(x)

    def forces(x):
        ctx.setPositions(x)
        return ctx.getState(getForces=True).getForces(asNumpy=True)._value

    f = forces(x)
    steps, ok_steps = 0, 0
    while steps < max_steps:
        fmax, net = residuals(f)
        if fmax <= tol and net <= tol * math.sqrt(n):
            return True, steps + 1, fmax, net
        steps += 1
        if (f * v).sum() > 0:
            ok_steps += 1
            if ok_steps > n_min:
                dt, alpha = min(dt * f_inc, dt_max), alpha * f_alpha
        else:
            ok_steps, dt, alpha = 0, dt * f_dec, alpha0
            x -= 0.5 * dt * v
            v[:] = 0.0
        v += dt * f
        fn, vn = np.linalg.norm(f), np.linalg.norm(v)
        if fn > 0:
            v = (1 - alpha) * v + alpha * vn * f / fn
        x += dt * v
        f = forces(x)
    return False, steps + 1, *residuals(f)


def from_state(folder, increment):
    """The next increment of a quasistatic run's folder, relaxed without and with the preconditioner."""
    scene, built, ctx = last_increment(folder)
    tol = scene.walls.quasistatic["force_tolerance"]
    z = ctx.getParameter("wall_moving_z") - increment * built.lattice.length
    x0 = ctx.getState(getPositions=True).getPositions(asNumpy=True)._value.copy()
    n = built.lattice.n_beads
    load = os.getloadavg()[0]
    print(f"{n} beads, CPU 1 thread, tol {tol:g}, increment {increment:g}, load average {load:.2f}")
    seconds = {}
    for name, precondition in (("L-BFGS", None), ("preconditioned L-BFGS", shell_preconditioner(built, ctx))):
        ctx.setParameter("wall_moving_z", z)
        ctx.setPositions(x0)
        t = time.perf_counter()
        r = relax(ctx, tol, precondition=precondition)
        seconds[name] = time.perf_counter() - t
        print(
            f"{name:22s} {r.evaluations:7d} evaluations {seconds[name]:8.1f} s"
            f"  converged {r.converged} max {r.max_force:.2e} energy {r.energy:.6e}"
            f"  load average {os.getloadavg()[0]:.2f}"
        )
    print(f"time ratio plain / preconditioned: {seconds['L-BFGS'] / seconds['preconditioned L-BFGS']:.2f}")


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--tol", type=float, default=1e-3)
    p.add_argument("--platform", default="Reference")
    p.add_argument("--no-fire", action="store_true")
    p.add_argument("--state", help="a quasistatic run folder: time its next increment instead")
    p.add_argument("--increment", type=float, default=1e-3, help="with --state: the increment, in L/L0")
    a = p.parse_args()
    if a.state:
        from_state(a.state, a.increment)
        return
    built = shell(a.platform)
    n = built.lattice.n_beads
    print(f"{n} beads, {a.platform}, tol {a.tol:g}, load average {os.getloadavg()[0]:.2f}")
    for strain in (0.001, 0.002):
        ctx = loaded(built, strain)
        t = time.perf_counter()
        r = relax(ctx, a.tol)
        print(
            f"strain {strain}: relax (L-BFGS)       {r.evaluations:7d} evaluations "
            f"{time.perf_counter() - t:7.2f} s"
            f"  converged {r.converged} max {r.max_force:.2e} imbalance {r.net_force:.2e}"
        )
        ctx = loaded(built, strain)
        t = time.perf_counter()
        r = relax(ctx, a.tol, precondition=shell_preconditioner(built, ctx))
        print(
            f"strain {strain}: relax (preconditioned){r.evaluations:7d} evaluations "
            f"{time.perf_counter() - t:7.2f} s"
            f"  converged {r.converged} max {r.max_force:.2e} imbalance {r.net_force:.2e}"
        )
        ctx = loaded(built, strain)
        t = time.perf_counter()
        ok, its, calls, fmax, net = openmm_cascade(ctx, a.tol, n)
        print(
            f"strain {strain}: LocalEnergyMinimizer {its:7d} iterations  {time.perf_counter() - t:7.2f} s"
            f"  converged {ok} max {fmax:.2e} imbalance {net:.2e} ({calls} calls, counted by a reporter)"
        )
        if not a.no_fire:
            ctx = loaded(built, strain)
            t = time.perf_counter()
            ok, evals, fmax, net = fire(ctx, a.tol, n)
            print(
                f"strain {strain}: FIRE                 {evals:7d} evaluations "
                f"{time.perf_counter() - t:7.2f} s"
                f"  converged {ok} max {fmax:.2e} imbalance {net:.2e}"
            )
    print(f"load average {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
