"""Throughput of the same shell in OpenMM (each platform present) and in LAMMPS, side by side.

The shell: R0 = 10, ks = 2e5, t = 0.23, the study's softening plasticity, excluded volume, a core
(R_in = 9) and both end walls, Langevin at T* = 0.01, gamma = 1, dt = 5e-4; the length is chosen
for the bead count (63 beads per ring).  Before any timing, OpenMM (Reference) and LAMMPS must
agree on the energy of every term at one deformed configuration (relative 1e-7), or this exits 1.

Each configuration runs ``--steps`` steps, ``--repeats`` times, the configurations interleaved
(the machine is shared: a slow moment then hits every configuration alike); the table gives the
median and the best steps/s, bead-steps/s, the CPU seconds the process used per step (less
sensitive to other users' load than wall-clock), and the ratio to LAMMPS at the same number of
threads (median to median, and best to best: the best of a few repeats is the least disturbed).

OpenMM variants: ``custom`` is the package's build (omm_coreshell.model.forces); ``compiled`` replaces
its bonded and external Custom forces with the prototype of scripts/compiled_force.py; ``+driver``
runs through openmm.app.Simulation with the WallReporter moving the wall every 10 steps, as a Run
does.

    python scripts/bench_throughput.py                       # 1e3 and 7.3e3 beads, a few minutes
    python scripts/bench_throughput.py --sizes 1000,10000,100000 --steps 200   # the full range
"""

from __future__ import annotations

import argparse
import csv
import os
import resource
import tempfile
import time
from pathlib import Path

import numpy as np
import openmm
from openmm import app

from omm_coreshell import WallReporter, build_system, scene_from_dict
from omm_coreshell.run.platform import available_platforms, kelvin, make_integrator
from omm_coreshell.validation import lammps_model

N_PER_RING = 63  # R0 = 10


def shell_scene(n_beads: int, **shell) -> object:
    """The benchmark scene with about n_beads beads (whole rings of 63)."""
    rings = max(4, int(round(n_beads / N_PER_RING)))
    L0 = (rings - 1) * np.sqrt(3) / 2
    sh = {"R0": 10.0, "L0": L0, "ks": 2e5, "t": 0.23, "plasticity": "softening", "excluded_volume": True}
    sh.update(shell)
    return scene_from_dict(
        {
            "shell": sh,
            "core": {"R_in": 9.0},
            "walls": {"v": -1e-4, "target": 0.5},
            "dynamics": {"temperature": 0.01, "friction": 1.0, "dt": 5e-4},
        }
    )


def deformed(built, seed=0):
    """Squeezed axially (non-bonded beads within the WCA range), bulged, noisy: every term is non-zero."""
    rng = np.random.default_rng(seed)
    x = built.positions.copy()
    x[:, 2] *= 0.6
    x[:, :2] *= (1 + 0.05 * np.sin(x[:, 2]))[:, None]
    return x + rng.normal(scale=0.12, size=x.shape)


def check_agreement(built, folder) -> dict:
    """Energies per term, OpenMM Reference against LAMMPS, at a deformed configuration;
    raise if they differ."""
    x = deformed(built)
    wall_z = (float(x[:, 2].min() - 0.3), float(x[:, 2].max() + 0.3))
    job = lammps_model.write_model(built, folder, positions=x, wall_z=wall_z)
    lmp = lammps_model.run_lammps(job)["energies"]
    ctx = openmm.Context(
        built.system, openmm.VerletIntegrator(1e-4), openmm.Platform.getPlatformByName("Reference")
    )
    ctx.setPositions(x)
    ctx.setParameter("wall_fixed_z", wall_z[0])
    ctx.setParameter("wall_moving_z", wall_z[1])
    out = {}
    for name, g in built.groups.items():
        e = ctx.getState(getEnergy=True, groups={g}).getPotentialEnergy()._value
        rel = abs(lmp[name] - e) / max(abs(e), 1e-12)
        out[name] = (e, lmp[name], rel)
        if not rel < 1e-7:
            raise SystemExit(
                f"OpenMM and LAMMPS disagree on {name}: {e!r} against {lmp[name]!r} (relative {rel:.2e})"
            )
    return out


def _cpu_seconds() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def time_openmm(built, system, platform, props, steps, driver=False) -> tuple[float, float]:
    """(steps/s wall-clock, CPU seconds per step) of LangevinMiddle on ``system`` from the built shell."""
    plat = openmm.Platform.getPlatformByName(platform)
    if driver:
        sim = app.Simulation(built.topology, system, make_integrator(built.scene), plat, props)
        ctx = sim.context
    else:
        ctx = openmm.Context(system, make_integrator(built.scene), plat, props)
    ctx.setPositions(built.positions)
    ctx.setVelocitiesToTemperature(kelvin(built.scene.dynamics.temperature), 1)
    if driver:
        WallReporter.for_scene(built).attach(sim)
        advance = sim.step
    else:
        advance = ctx.getIntegrator().step
    advance(20)
    ctx.getState(getPositions=True)
    t, c = time.perf_counter(), _cpu_seconds()
    advance(steps)
    ctx.getState(getPositions=True)
    wall, cpu = time.perf_counter() - t, _cpu_seconds() - c
    del ctx
    return steps / wall, cpu / steps


def _alone(built, names):
    """A System with the beads of ``built`` and copies of its forces called ``names``."""
    import copy

    s = openmm.System()
    for i in range(built.system.getNumParticles()):
        s.addParticle(built.system.getParticleMass(i))
    for f in built.system.getForces():
        if f.getName() in names:
            s.addForce(copy.deepcopy(f))
    return s


def _alternatives(built) -> dict:
    """Forces that could replace the package's, for the breakdown: stock Harmonic forces (same physics
    without plasticity, no global parameter) and core + both walls merged into one CustomExternalForce."""
    sc = built.scene
    hb = openmm.HarmonicBondForce()
    for (a, b), r in zip(built.lattice.bonds.tolist(), built.rest_lengths.tolist()):
        hb.addBond(a, b, r, sc.shell.ks)
    ha = openmm.HarmonicAngleForce()
    for (a, b, c), t in zip(built.lattice.angles.tolist(), built.rest_angles.tolist()):
        ha.addAngle(a, b, c, t, sc.shell.bending_stiffness)
    rc = 2 ** (1 / 6)
    w = lambda d, s, e: f"step({rc * s!r} - ({d}))*{e!r}*(4*(({s!r}/({d}))^6)*((({s!r}/({d}))^6) - 1) + 1)"  # noqa: E731
    merged = openmm.CustomExternalForce(
        " + ".join(
            [
                w(f"sqrt(x*x + y*y) - {sc.core.R_in!r}", sc.core.sigma, sc.core.epsilon),
                w("z - wall_fixed_z", sc.walls.sigma, sc.walls.epsilon),
                w("wall_moving_z - z", sc.walls.sigma, sc.walls.epsilon),
            ]
        )
    )
    merged.addGlobalParameter("wall_fixed_z", built.wall_z0[0])
    merged.addGlobalParameter("wall_moving_z", built.wall_z0[1])
    for i in range(built.lattice.n_beads):
        merged.addParticle(i, [])
    return {"HarmonicBondForce": hb, "HarmonicAngleForce": ha, "core+walls merged": merged}


def breakdown(built, steps, repeats, compiled=True) -> list[dict]:
    """CPU ms per step (1 thread, LangevinMiddle) of each force alone, above the integrator with no force."""
    cases = {"integrator only": _alone(built, [])}
    for name in built.groups:
        cases[name] = _alone(built, [name])
    cases["walls (both)"] = _alone(built, ["wall_fixed", "wall_moving"])
    cases["all (package)"] = built.system
    for name, f in _alternatives(built).items():
        s = _alone(built, [])
        s.addForce(f)
        cases[name] = s
    if compiled:
        import compiled_force

        for name in ("stretch", "bend", "core"):
            cases[f"compiled {name}"] = compiled_force.compiled_system(built, terms=(name,))
            for i in reversed(range(cases[f"compiled {name}"].getNumForces())):
                if cases[f"compiled {name}"].getForce(i).getName() != name:
                    cases[f"compiled {name}"].removeForce(i)
        cases["all (compiled)"] = compiled_force.compiled_system(built)
    times = {k: [] for k in cases}
    for _ in range(repeats):
        for k, s in cases.items():
            times[k].append(time_openmm(built, s, "CPU", {"Threads": "1"}, steps)[1] * 1e3)
    base = float(np.median(times["integrator only"]))
    rows = []
    print(
        f"\nwhere the time goes ({built.lattice.n_beads} beads, CPU platform, 1 thread, CPU ms per step, "
        f"median of {repeats}):"
    )
    for k, v in times.items():
        med = float(np.median(v))
        extra = med - base if k != "integrator only" else med
        rows.append({"case": k, "cpu_ms_per_step": med, "above_integrator_ms": extra})
        print(f"  {k:26s} {med:7.3f}   {'+' if k != 'integrator only' else ' '}{extra:6.3f}")
    return rows


def configurations(args) -> list[dict]:
    plats = available_platforms()
    out = []
    for th in args.threads:
        if args.lammps:
            out.append({"engine": "lammps", "variant": "lammps", "threads": th})
        if "CPU" in args.platforms:
            out.append({"engine": "openmm", "variant": "custom", "platform": "CPU", "threads": th})
        if args.compiled and "CPU" in args.platforms:
            out.append({"engine": "openmm", "variant": "compiled", "platform": "CPU", "threads": th})
    if args.driver and "CPU" in args.platforms:
        out.append({"engine": "openmm", "variant": "custom+driver", "platform": "CPU", "threads": 1})
    for gpu in ("CUDA", "OpenCL", "HIP"):
        if gpu in plats and gpu in args.platforms:
            for p in args.precisions:
                out.append(
                    {"engine": "openmm", "variant": "custom", "platform": gpu, "precision": p, "threads": 0}
                )
    if "Reference" in args.platforms:
        out.append({"engine": "openmm", "variant": "custom", "platform": "Reference", "threads": 1})
    return out


def label(cfg) -> str:
    if cfg["engine"] == "lammps":
        return f"LAMMPS {cfg['threads']}T"
    p = cfg["platform"] + (f"-{cfg['precision']}" if cfg.get("precision") else "")
    return f"OpenMM {p} {cfg['variant']}" + (f" {cfg['threads']}T" if cfg["platform"] == "CPU" else "")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", default="1000,7308", help="bead counts, comma separated (default %(default)s)")
    ap.add_argument("--steps", type=int, default=400, help="steps per timing (default %(default)s)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument(
        "--threads", default="1,2", help="CPU threads for OpenMM CPU and LAMMPS (default %(default)s)"
    )
    ap.add_argument(
        "--platforms", default="CPU,OpenCL,CUDA,HIP", help="OpenMM platforms to time (add Reference)"
    )
    ap.add_argument("--precisions", default="single,mixed")
    ap.add_argument(
        "--no-compiled", dest="compiled", action="store_false", help="skip the compiled-force prototype"
    )
    ap.add_argument(
        "--no-driver", dest="driver", action="store_false", help="skip the Simulation+WallReporter timing"
    )
    ap.add_argument(
        "--no-lammps",
        dest="lammps",
        action="store_false",
        help="time OpenMM only (no agreement check, no ratio): e.g. on a GPU machine without lammps",
    )
    ap.add_argument("--breakdown", action="store_true", help="also time each force alone (CPU, 1 thread)")
    ap.add_argument(
        "--breakdown-only", action="store_true", help="only the breakdown (no LAMMPS, no platforms)"
    )
    ap.add_argument("--csv", default="out/bench_throughput.csv")
    args = ap.parse_args(argv)
    if args.breakdown_only:
        args.breakdown, args.lammps = True, False
    args.threads = [int(t) for t in args.threads.split(",")]
    args.platforms = args.platforms.split(",")
    args.precisions = args.precisions.split(",")
    if args.lammps and lammps_model.lammps_available():
        raise SystemExit(f"LAMMPS is needed: {lammps_model.lammps_available()}")
    if args.compiled:
        import compiled_force
    rows = []
    for n in [int(s) for s in args.sizes.split(",")]:
        built = build_system(shell_scene(n))
        nb = built.lattice.n_beads
        with tempfile.TemporaryDirectory() as tmp:
            if args.lammps:
                agree = check_agreement(built, Path(tmp) / "check")
                print(
                    f"\n{nb} beads (R0 = 10, L0 = {built.scene.shell.length:.1f}): OpenMM and LAMMPS "
                    "agree on every term: " + ", ".join(f"{k} {v[2]:.0e}" for k, v in agree.items()),
                    flush=True,
                )
                job = lammps_model.write_model(built, Path(tmp) / "run")
            else:
                print(f"\n{nb} beads (R0 = 10, L0 = {built.scene.shell.length:.1f}), OpenMM only", flush=True)
            systems = {"custom": built.system, "custom+driver": built.system}
            if args.compiled:
                systems["compiled"] = compiled_force.compiled_system(built)
            cfgs = configurations(args) if not args.breakdown_only else []
            results = {label(c): [] for c in cfgs}
            for rep in range(args.repeats):
                for c in cfgs:
                    if c["engine"] == "lammps":
                        r = lammps_model.run_lammps(
                            job, steps=args.steps, threads=c["threads"], energies=False
                        )
                        results[label(c)].append((r["steps_per_s"][0], r["cpu_s_per_step"][0]))
                    else:
                        props = {}
                        if c["platform"] == "CPU":
                            props["Threads"] = str(c["threads"])
                        if c.get("precision"):
                            props["Precision"] = c["precision"]
                        steps = args.steps if c["platform"] != "Reference" else max(20, args.steps // 10)
                        results[label(c)].append(
                            time_openmm(
                                built,
                                systems[c["variant"]],
                                c["platform"],
                                props,
                                steps,
                                driver="driver" in c["variant"],
                            )
                        )
        lmp = {c["threads"]: [r[0] for r in results[label(c)]] for c in cfgs if c["engine"] == "lammps"}
        if cfgs:
            print(
                f"{'configuration':34s} {'steps/s':>8s} {'best':>7s} {'bead-steps/s':>12s} "
                f"{'CPU ms/step':>11s} {'vs LAMMPS':>9s} {'best/best':>9s}  repeats"
            )
        for c in cfgs:
            v = results[label(c)]
            sps, best = float(np.median([r[0] for r in v])), float(max(r[0] for r in v))
            cpu = float(np.median([r[1] for r in v])) * 1e3
            th = (c["threads"] if c["threads"] in lmp else max(lmp)) if lmp else None
            ratio = sps / np.median(lmp[th]) if lmp else float("nan")
            ratio_best = best / max(lmp[th]) if lmp else float("nan")
            print(
                f"{label(c):34s} {sps:8.0f} {best:7.0f} {sps * nb:12.3g} {cpu:11.3f} {ratio:9.2f} "
                f"{ratio_best:9.2f}  "
                + " ".join(f"{r[0]:.0f}" for r in v),
                flush=True,
            )
            rows.append(
                {
                    "n_beads": nb,
                    "configuration": label(c),
                    "steps_per_s": sps,
                    "best_steps_per_s": best,
                    "bead_steps_per_s": sps * nb,
                    "cpu_ms_per_step": cpu,
                    "ratio_to_lammps": ratio,
                    "best_ratio_to_lammps": ratio_best,
                    "lammps_threads_compared": th if th else "",
                    "repeats": " ".join(f"{r[0]:.1f}" for r in v),
                }
            )
        if args.breakdown:
            bd = breakdown(built, args.steps, args.repeats, args.compiled)
            bpath = Path(args.csv).with_name(Path(args.csv).stem + f"_breakdown_{nb}.csv")
            bpath.parent.mkdir(parents=True, exist_ok=True)
            with open(bpath, "w", newline="") as fh:
                w = csv.DictWriter(fh, fieldnames=list(bd[0]))
                w.writeheader()
                w.writerows(bd)
    out = Path(args.csv)
    out.parent.mkdir(parents=True, exist_ok=True)
    if not rows:
        return
    with open(out, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    print(f"\nwrote {out}; load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")


if __name__ == "__main__":
    main()
