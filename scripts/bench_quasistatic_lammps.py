"""The quasi-static loading path side by side with LAMMPS's minimisers: the same shell, the same wall
positions, the same start, carry and seeded imperfection before each relaxation, the same force
criterion (the largest per-bead force at most the scene's force_tolerance; LAMMPS's
``min_modify norm max``). Prints, per minimiser, force evaluations, seconds and ms an evaluation, the
ratios to this package's preconditioned L-BFGS, and how far each one's equilibria (energy, the
moving wall's force, positions) are from it, with the load average before and after.

    .venv/bin/python scripts/bench_quasistatic_lammps.py [--increments 20] [--increment 1e-3]
        [--lammps 'cg,line forcezero' cg fire] [--scene SCENE | --state RUN_DIR]

Default shell: the rate ladder's small thick shell at the study's proportions (R0 6, t 0.69, R_in
5.4, L0 90, free ends, softening plasticity), from its relaxed start along the elastic branch (the
first buckle is near L/L0 0.977: keep increments x increment below 0.02 for one branch on both
sides). With ``--scene`` it starts at that quasistatic scene's relaxed start; with ``--state`` (a
quasistatic run folder: its scene.toml and state.xml) at that run's last accepted state, a bent
branch. Both engines run one thread on the CPU (this
package's CPU platform with its compiled forces; LAMMPS serial, so its OpenMP wait policy does not
enter). Reduced LJ units. Needs the ``lammps`` extra (omm_coreshell.validation.lammps_model).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from omm_coreshell import build_system, make_context, scene_from_dict
from omm_coreshell.model.scene import load_scene
from omm_coreshell.model.schema import SceneError
from omm_coreshell.run.precondition import shell_preconditioner
from omm_coreshell.run.quasistatic import carried
from omm_coreshell.run.relax import moving_beads, relax
from omm_coreshell.validation import lammps_model

sys.path.insert(0, str(Path(__file__).resolve().parent))
from relaxation_checks import last_increment  # noqa: E402

SMALL_THICK = {
    "shell": {"R0": 6.0, "L0": 90.0, "t": 0.69, "ks": 2e5},
    "core": {"R_in": 5.4},
    "walls": {"v": -0.1, "target": 0.9, "protocol": "quasistatic"},
    "dynamics": {"temperature": 0.01, "seed": 1},
    "run": {"platform": "CPU", "threads": 1},
}


def ours(built, ctx, x0, z0, walls, kicks, tol, precondition, reach):
    """The loading path with this package's relax: one row per wall position."""
    free = moving_beads(ctx)
    group = built.groups["wall_moving"]
    rows, x, z_now = [], x0, z0
    for z, kick in zip(walls, kicks):
        x = carried(x, z_now, z_now - z, reach) + kick
        ctx.setParameter("wall_moving_z", z)
        ctx.setPositions(x)
        t = time.perf_counter()
        r = relax(ctx, tol, precondition=precondition, free=free)
        seconds = time.perf_counter() - t
        f = ctx.getState(getForces=True, groups={group}).getForces(asNumpy=True)._value
        x = ctx.getState(getPositions=True).getPositions(asNumpy=True)._value.copy()
        rows.append(
            {
                "z": z,
                "evaluations": r.evaluations,
                "seconds": seconds,
                "energy": r.energy,
                "wall_force": -float(f[:, 2].sum()),
                "max_force": r.max_force,
                "net_force": r.net_force,
                "converged": r.converged,
            }
        )
        z_now = z
    return rows, x


def start(a):
    """(built, ctx, x0, z0, tolerance, label) of the chosen start."""
    if a.state:
        scene, built, ctx = last_increment(a.state)
        label = f"{a.state}'s last state"
    else:
        scene = load_scene(a.scene) if a.scene else scene_from_dict(SMALL_THICK)
        if scene.walls.mode != "quasistatic":
            raise SystemExit(f"{a.scene} is a {scene.walls.mode} scene; this needs a quasistatic one")
        built = build_system(scene)
        scene = built.scene
        ctx = make_context(built, platform="CPU", threads=1)
        label = "the relaxed start"
    tol = scene.walls.quasistatic["force_tolerance"]
    if not a.state:
        relax(ctx, tol, precondition=shell_preconditioner(built, ctx))
    x0 = ctx.getState(getPositions=True).getPositions(asNumpy=True)._value.copy()
    return built, ctx, x0, ctx.getParameter("wall_moving_z"), tol, label


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--increments", type=int, default=20)
    p.add_argument("--increment", type=float, default=1e-3, help="of L/L0")
    p.add_argument(
        "--lammps",
        nargs="+",
        default=["cg,line forcezero"],
        help="LAMMPS minimisers, each 'STYLE[,MIN_MODIFY KEYWORDS]' (default: cg with the forcezero line"
        " search, the fastest of cg, sd, fire and quickmin here)",
    )
    p.add_argument(
        "--scene", help="a quasistatic scene file: start at its relaxed start (default: the small shell)"
    )
    p.add_argument("--state", help="a quasistatic run folder: start at its last accepted state")
    p.add_argument("--fire-dt", type=float, help="LAMMPS fire's timestep (default the scene's dt)")
    p.add_argument("--no-plain", action="store_true", help="skip this package's plain L-BFGS")
    a = p.parse_args()
    if a.increments < 1:
        p.error(f"--increments must be at least 1, got {a.increments}")
    if not 0 < a.increment < 1:  # NaN too
        p.error(f"--increment must lie in (0, 1) of L/L0, got {a.increment}")
    if a.fire_dt is not None and not a.fire_dt > 0:
        p.error(f"--fire-dt must be positive, got {a.fire_dt}")
    if a.scene and a.state:
        p.error("give --scene or --state, not both")
    reason = lammps_model.lammps_available()
    if reason:
        raise SystemExit(f"LAMMPS is not available here: {reason}")
    try:
        built, ctx, x0, z0, tol, label = start(a)
    except SceneError as exc:  # a scene file (or a run folder's scene.toml) that does not load
        raise SystemExit(str(exc)) from None
    scene, length, n = built.scene, built.lattice.length, built.lattice.n_beads
    walls = [z0 - (k + 1) * a.increment * length for k in range(a.increments)]
    q = scene.walls.quasistatic
    rng = np.random.default_rng(scene.dynamics.seed)
    kicks = rng.normal(0.0, q["imperfection_size"], (a.increments, n, 3))
    L_start = built.wall_length(z0) / length
    print(
        f"{n} beads, from {label} (L/L0 {L_start:.5f}), {a.increments} increments of {a.increment:g} L/L0,"
        f" force tolerance {tol:g}, one thread each; load average {os.getloadavg()[0]:.2f}"
    )
    results = {}
    variants = [("omm preconditioned L-BFGS", shell_preconditioner(built, ctx))]
    if not a.no_plain:
        variants.append(("omm L-BFGS", None))
    for name, precondition in variants:
        t = time.perf_counter()
        rows, x = ours(built, ctx, x0, z0, walls, kicks, tol, precondition, scene.walls.range)
        results[name] = (rows, x, time.perf_counter() - t)
    with tempfile.TemporaryDirectory() as tmp:
        job = lammps_model.write_model(
            built, tmp, positions=x0, wall_z=(ctx.getParameter("wall_fixed_z"), z0)
        )
        for spec in a.lammps:
            style, _, modify = spec.partition(",")
            t = time.perf_counter()
            try:
                got = lammps_model.minimize_lammps(
                    job,
                    walls,
                    tol,
                    style=style,
                    carry_range=scene.walls.range,
                    kicks=kicks,
                    timestep=a.fire_dt if style in ("fire", "quickmin") else None,
                    modify=modify,
                )
            except RuntimeError as exc:  # LAMMPS refused the style or its keywords: its ERROR line
                lines = str(exc).splitlines()
                why = next((ln.strip() for ln in reversed(lines) if "ERROR" in ln), lines[-1])
                raise SystemExit(f"LAMMPS minimiser {spec!r}: {why}") from None
            results[f"LAMMPS {style} {modify}".strip()] = (
                got["steps"],
                np.array(got["positions"]),
                time.perf_counter() - t,
            )
    ref_rows, ref_x, _ = results["omm preconditioned L-BFGS"]
    ref_evals = sum(r["evaluations"] for r in ref_rows)
    ref_s = sum(r["seconds"] for r in ref_rows)
    span = a.increments * a.increment
    print(
        f"\n{'minimiser':28s} {'evals':>8s} {'per unit L/L0':>13s} {'s':>7s} {'ms/eval':>8s}"
        f" {'evals/ref':>9s} {'s/ref':>6s} {'met tol':>7s} {'worst fmax':>10s} {'max |dE|/E':>10s}"
        f" {'max |dF|/F':>10s} {'max |dx|':>9s}"
    )
    for name, (rows, x, _) in results.items():
        evals = sum(r["evaluations"] for r in rows)
        secs = sum(r["seconds"] for r in rows)
        met = sum(r["max_force"] <= tol * (1 + 1e-9) for r in rows)
        worst = max(r["max_force"] for r in rows)
        pairs = list(zip(rows, ref_rows))
        de = max(abs(r["energy"] - q0["energy"]) / abs(q0["energy"]) for r, q0 in pairs)
        df = max(abs(r["wall_force"] - q0["wall_force"]) / abs(q0["wall_force"]) for r, q0 in pairs)
        dx = float(np.abs(x - ref_x).max())
        print(
            f"{name:28s} {evals:8d} {evals / span:13.3g} {secs:7.1f} {1e3 * secs / max(evals, 1):8.2f}"
            f" {evals / ref_evals:9.2f} {secs / ref_s:6.2f} {met:4d}/{len(rows):<2d} {worst:10.2e} {de:10.2e}"
            f" {df:10.2e} {dx:9.2e}"
        )
    print("\nper increment (evaluations; L/L0 after it; F of the preconditioned L-BFGS):")
    names = list(results)
    print(f"{'L/L0':>8s} {'F':>10s} " + " ".join(f"{nm.replace('omm ', ''):>26.26s}" for nm in names))
    for k, q0 in enumerate(ref_rows):
        L = built.wall_length(q0["z"]) / length
        print(
            f"{L:8.5f} {q0['wall_force']:10.4g} "
            + " ".join(f"{results[nm][0][k]['evaluations']:26d}" for nm in names)
        )
    stops = {r.get("stop") for nm in names if nm.startswith("LAMMPS") for r in results[nm][0]}
    print(f"\nLAMMPS stopping criteria: {sorted(s for s in stops if s)}")
    print(f"load average {os.getloadavg()[0]:.2f} (1 min), {os.getloadavg()[1]:.2f} (5 min)")


if __name__ == "__main__":
    main()
