"""Two checks of the quasistatic protocol's relaxation (docs/protocols.md, "The minimiser"):

``saddle``: run a quasistatic scene's protocol from rest, with the preconditioned relaxation or the
plain L-BFGS (``--plain``), and at the first increments past each ``--at`` L/L0 print the lowest
Hessian eigenvalues of the accepted state (run/stability.py's LOBPCG, converged: 300 iterations,
on the Reference platform; its Ritz values bound the eigenvalues from above, so a negative one
proves the state unstable; the null symmetries projected out), the centre
line's largest distance from the axis, and what a relaxation to a tolerance ten times tighter does
from it with either minimiser.

    python scripts/relaxation_checks.py saddle SCENE [--plain] --at 0.980 0.978 0.976 0.972

``path``: from a quasistatic run folder's last accepted state (scene.toml, state.xml), one increment
of ``--increment`` of L/L0 relaxed in one step and in ``--substeps`` sub-steps, with and without the
preconditioner; prints each end state's energy and evaluations and their distances pair by pair
(the sub-stepped states are the loading path's).

    python scripts/relaxation_checks.py path RUN_DIR --increment 1e-3 --substeps 10

CPU platform, one thread, for the protocol's relaxations; reduced LJ units.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np
import openmm

from omm_coreshell import build_system, make_context
from omm_coreshell.model.scene import load_scene
from omm_coreshell.model.schema import SceneError
from omm_coreshell.run.integrity import checksum_problem
from omm_coreshell.run.precondition import shell_preconditioner
from omm_coreshell.run.quasistatic import Quasistatic
from omm_coreshell.run.relax import relax
from omm_coreshell.run.restart import STATE_FILE, load_state
from omm_coreshell.run.stability import lowest_curvatures


def last_increment(folder):
    """(scene, built, Context) of a quasistatic run folder at its last accepted increment: its
    scene.toml built, and its state.xml on the CPU platform with one thread (the protocol's own
    relaxations'; state.xml loads on any platform, checkpoint.chk only on the one that wrote it)."""
    folder = Path(folder)
    for name in ("scene.toml", STATE_FILE):
        if not (folder / name).is_file():
            raise SystemExit(f"{folder} has no {name}: not a run folder, or one without a checkpoint yet")
    try:
        scene = load_scene(folder / "scene.toml")
    except SceneError as exc:
        raise SystemExit(str(exc)) from None
    if scene.walls.mode != "quasistatic":
        raise SystemExit(f"{folder} is a {scene.walls.mode} run; these checks need a quasistatic one")
    built = build_system(scene)
    ctx = make_context(built, platform="CPU", threads=1)
    damaged = checksum_problem(folder / STATE_FILE)
    try:
        if damaged:
            raise ValueError(damaged)
        ctx.setState(load_state(folder / STATE_FILE))
    except (ValueError, UnicodeDecodeError, openmm.OpenMMException) as exc:
        raise SystemExit(f"{folder / STATE_FILE}: cannot be used ({str(exc).splitlines()[0]})") from None
    return scene, built, ctx


def positions(ctx) -> np.ndarray:
    return ctx.getState(getPositions=True).getPositions(asNumpy=True)._value.copy()


def centre_line_offset(built, x) -> float:
    """The largest distance of a ring's centroid from the axis, sigma."""
    lat = built.lattice
    c = x.reshape(lat.n_rings, lat.n_per_ring, 3)[:, :, :2].mean(axis=1)
    return float(np.sqrt((c**2).sum(axis=1)).max())


def lowest_eigenvalues(ref, precondition, x, z, free, block=4, iterations=300) -> np.ndarray:
    """The ``block`` lowest Ritz values of the Hessian at (x, z), converged (run/stability.py's test
    with many more iterations than a run's), on the Reference Context ``ref``, the null symmetries
    projected out."""
    ref.setParameter("wall_moving_z", z)
    ref.setPositions(x)
    return lowest_curvatures(ref, free, precondition, block=block, iterations=iterations).values


def saddle(args) -> None:
    scene = load_scene(args.scene)
    built = build_system(scene)
    ctx = make_context(built, platform="CPU", threads=1)
    ref = make_context(built, platform="Reference")
    ctx.setVelocities(0 * built.positions)
    pre = shell_preconditioner(built, ctx)
    q = Quasistatic.for_scene(built, ctx, precondition=None if args.plain else pre)
    q.start()
    tol = scene.walls.quasistatic["force_tolerance"]
    marks = sorted(args.at, reverse=True)
    kind = "plain L-BFGS" if args.plain else "preconditioned"
    load = os.getloadavg()[0]
    print(f"{built.lattice.n_beads} beads, protocol relaxed by the {kind}; load average {load:.2f}")
    while marks:
        inc = q.advance()
        x_over = q.L / built.lattice.length
        if x_over > marks[0]:
            continue
        while marks and x_over <= marks[0]:
            marks.pop(0)
        z, x = ctx.getParameter("wall_moving_z"), positions(ctx)
        values = lowest_eigenvalues(ref, pre, x, z, q.free)
        line = (
            f"L/L0 {x_over:.4f}: E {inc.relaxed.energy:.4f}, centre line {centre_line_offset(built, x):.4f},"
            f" lowest eigenvalues {np.array2string(values, precision=4)}"
        )
        for name, p in (("plain", None), ("preconditioned", pre)):
            ctx.setPositions(x)
            r = relax(ctx, tol / 10, precondition=p)
            y = positions(ctx)
            line += (
                f"\n    to {tol / 10:g} by the {name}: dE {r.energy - inc.relaxed.energy:+.4f},"
                f" centre line {centre_line_offset(built, y):.4f}, {r.evaluations} evaluations"
            )
        ctx.setPositions(x)
        print(line, flush=True)


def path(args) -> None:
    scene, built, ctx = last_increment(args.run)
    tol = scene.walls.quasistatic["force_tolerance"]
    z0, x0 = ctx.getParameter("wall_moving_z"), positions(ctx)
    pre = shell_preconditioner(built, ctx)
    dL = args.increment * built.lattice.length
    print(f"{built.lattice.n_beads} beads, from L/L0 = {built.wall_length(z0) / built.lattice.length:.5f}")
    ends = {}
    for name, p in (("plain", None), ("preconditioned", pre)):
        for k in (1, args.substeps):
            ctx.setPositions(x0)
            spent, t = 0, time.perf_counter()
            for i in range(1, k + 1):
                ctx.setParameter("wall_moving_z", z0 - dL * i / k)
                r = relax(ctx, tol, precondition=p)
                spent += r.evaluations
            ends[(name, k)] = (positions(ctx), r.energy)
            print(
                f"{name:15s} in {k:3d} steps: E {r.energy:.4f}, {spent} evaluations,"
                f" {time.perf_counter() - t:.0f} s (load average {os.getloadavg()[0]:.2f})",
                flush=True,
            )
    keys = list(ends)
    for i, a in enumerate(keys):
        for b in keys[i + 1 :]:
            d = float(np.sqrt(((ends[a][0] - ends[b][0]) ** 2).sum(axis=1)).max())
            print(f"{a} against {b}: largest distance {d:.3g} sigma, dE {ends[b][1] - ends[a][1]:+.4f}")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="check", required=True)
    s = sub.add_parser("saddle")
    s.add_argument("scene")
    s.add_argument("--plain", action="store_true")
    s.add_argument("--at", type=float, nargs="+", required=True)
    s.set_defaults(func=saddle)
    q = sub.add_parser("path")
    q.add_argument("run")
    q.add_argument("--increment", type=float, default=1e-3)
    q.add_argument("--substeps", type=int, default=10)
    q.set_defaults(func=path)
    args = p.parse_args()
    args.func(args)


if __name__ == "__main__":
    main()
