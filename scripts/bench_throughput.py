"""Throughput of the package's default CPU run against LAMMPS, side by side, and the floor of a step.

The shell: R0 = 10, ks = 2e5, t = 0.23, excluded volume, a core (R_in = 9) and both end walls,
Langevin at T* = 0.01, gamma = 1, dt = 5e-4; the length is chosen for the bead count (63 beads per
ring).  Two models: ``softening`` (the study's; LAMMPS runs it with ``angle_style table``) and
``elastic`` (plasticity "none"; LAMMPS ``angle_style harmonic``).

OpenMM runs the package's System as a run builds it by default (``run.forces = "auto"``: the
compiled shell force of plugin/ on the CPU platform where it is built, else the Custom forces),
and, for comparison, with ``run.forces = "custom"``.  Before any timing, both Systems (Reference
platform) and LAMMPS must agree on the energy of every term at one deformed configuration
(relative 1e-7), or this exits 1.

Each configuration runs ``--steps`` steps, ``--repeats`` times, the configurations interleaved
(the machine is shared: a slow moment then hits every configuration alike).  LAMMPS runs under
OMP_WAIT_POLICY=ACTIVE and =PASSIVE; both are reported and OpenMM is compared with the faster of
the two at the same thread count.  The table gives the median and the best steps/s, bead-steps/s,
the CPU seconds the process used per step, and the ratio to LAMMPS (median to median, best to
best).  The load average is printed with each table.

The floor of a step (``--floor``, on by default): CPU ms per step of the integrator alone on a
System of the same beads and no force, then with the WCA added, then with each term of the
package's System added in turn (stretch, bend, core, walls): the last line is the whole System.

    python scripts/bench_throughput.py --sizes 7308,44000 --steps 300 --repeats 3
    python scripts/bench_throughput.py --sizes 7308 --models softening --no-lammps   # OpenMM only
"""

from __future__ import annotations

import argparse
import contextlib
import copy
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
from omm_coreshell.model import plugin
from omm_coreshell.run.platform import available_platforms, kelvin, make_integrator
from omm_coreshell.validation import lammps_model

N_PER_RING = 63  # R0 = 10
MODELS = {"softening": "softening", "elastic": "none"}
POLICIES = ("ACTIVE", "PASSIVE")


def shell_scene(n_beads: int, plasticity: str = "softening", forces: str = "auto", **shell) -> object:
    """The benchmark scene with about n_beads beads (whole rings of 63)."""
    rings = max(4, int(round(n_beads / N_PER_RING)))
    L0 = (rings - 1) * np.sqrt(3) / 2
    sh = {"R0": 10.0, "L0": L0, "ks": 2e5, "t": 0.23, "plasticity": plasticity, "excluded_volume": True}
    sh.update(shell)
    return scene_from_dict(
        {
            "shell": sh,
            "core": {"R_in": 9.0},
            "walls": {"v": -1e-4, "target": 0.5},
            "dynamics": {"temperature": 0.01, "friction": 1.0, "dt": 5e-4},
            "run": {"forces": forces},
        }
    )


def deformed(built, seed=0):
    """Squeezed axially (non-bonded beads within the WCA range), bulged, noisy: every term is non-zero."""
    rng = np.random.default_rng(seed)
    x = built.positions.copy()
    x[:, 2] *= 0.6
    x[:, :2] *= (1 + 0.05 * np.sin(x[:, 2]))[:, None]
    return x + rng.normal(scale=0.12, size=x.shape)


def check_agreement(builts: dict, folder) -> dict:
    """Energies per term of each System (Reference platform) against LAMMPS at a deformed
    configuration; exit 1 if one differs by more than 1e-7 relative.  builts: label -> BuiltSystem."""
    first = next(iter(builts.values()))
    x = deformed(first)
    wall_z = (float(x[:, 2].min() - 0.3), float(x[:, 2].max() + 0.3))
    job = lammps_model.write_model(first, folder, positions=x, wall_z=wall_z)
    lmp = lammps_model.run_lammps(job)["energies"]
    out = {}
    for label, built in builts.items():
        ctx = openmm.Context(
            built.system, openmm.VerletIntegrator(1e-4), openmm.Platform.getPlatformByName("Reference")
        )
        ctx.setPositions(x)
        ctx.setParameter("wall_fixed_z", wall_z[0])
        ctx.setParameter("wall_moving_z", wall_z[1])
        for name, g in built.groups.items():
            e = ctx.getState(getEnergy=True, groups={g}).getPotentialEnergy()._value
            rel = abs(lmp[name] - e) / max(abs(e), 1e-12)
            out[(label, name)] = rel
            if not rel < 1e-7:
                raise SystemExit(
                    f"OpenMM ({label}) and LAMMPS disagree on {name}: {e!r} against {lmp[name]!r} "
                    f"(relative {rel:.2e})"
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


@contextlib.contextmanager
def wait_policy(policy: str):
    """OMP_WAIT_POLICY for the LAMMPS worker (run_lammps keeps a value the environment sets)."""
    old = os.environ.get("OMP_WAIT_POLICY")
    os.environ["OMP_WAIT_POLICY"] = policy
    try:
        yield
    finally:
        if old is None:
            del os.environ["OMP_WAIT_POLICY"]
        else:
            os.environ["OMP_WAIT_POLICY"] = old


def _with(built, names):
    """A System with the beads of ``built`` and copies of its forces called ``names``."""
    s = openmm.System()
    for i in range(built.system.getNumParticles()):
        s.addParticle(built.system.getParticleMass(i))
    for f in built.system.getForces():
        if f.getName() in names:
            s.addForce(copy.deepcopy(f))
    return s


def floor(built, steps, repeats, threads) -> list[dict]:
    """CPU ms per step (LangevinMiddle, CPU platform): no force, then + WCA, then + each term in turn."""
    order = ["wca", "stretch", "bend", "core", "wall_fixed", "wall_moving", "clamp"]
    present = [n for n in order if n in built.groups]
    cases = {"integrator alone (no force)": _with(built, [])}
    for k in range(len(present)):
        cases["+ " + present[k]] = _with(built, present[: k + 1])
    rows = []
    for th in threads:
        times = {k: [] for k in cases}
        for _ in range(repeats):
            for k, s in cases.items():
                times[k].append(time_openmm(built, s, "CPU", {"Threads": str(th)}, steps)[1] * 1e3)
        print(
            f"\nfloor of a step ({built.lattice.n_beads} beads, {built.scene.shell.plasticity}, forces "
            f"{'compiled' if built.compiled else 'Custom'}, CPU platform, {th} thread(s); CPU ms per step, "
            f"median of {repeats}; load average {os.getloadavg()[0]:.2f}):"
        )
        prev = None
        for k, v in times.items():
            med = float(np.median(v))
            inc = med - prev if prev is not None else med
            prev = med
            rows.append(
                {
                    "n_beads": built.lattice.n_beads,
                    "plasticity": built.scene.shell.plasticity,
                    "threads": th,
                    "case": k,
                    "cpu_ms_per_step": med,
                    "added_ms": inc,
                }
            )
            print(f"  {k:30s} {med:8.3f}   {'+' if k.startswith('+') else ' '}{inc:7.3f}")
    return rows


def configurations(args) -> list[dict]:
    plats = available_platforms()
    out = []
    for th in args.threads:
        if args.lammps:
            for pol in POLICIES:
                out.append({"engine": "lammps", "variant": pol, "threads": th})
        if "CPU" in args.platforms:
            out.append({"engine": "openmm", "variant": "auto", "platform": "CPU", "threads": th})
            if args.custom:
                out.append({"engine": "openmm", "variant": "custom", "platform": "CPU", "threads": th})
    if args.driver and "CPU" in args.platforms:
        out.append({"engine": "openmm", "variant": "auto+driver", "platform": "CPU", "threads": 1})
    for gpu in ("CUDA", "OpenCL", "HIP"):
        if gpu in plats and gpu in args.platforms:
            for p in args.precisions:
                out.append(
                    {"engine": "openmm", "variant": "custom", "platform": gpu, "precision": p, "threads": 0}
                )
    return out


def label(cfg) -> str:
    if cfg["engine"] == "lammps":
        return f"LAMMPS {cfg['threads']}T {cfg['variant']}"
    p = cfg["platform"] + (f"-{cfg['precision']}" if cfg.get("precision") else "")
    return f"OpenMM {p} {cfg['variant']}" + (f" {cfg['threads']}T" if cfg["platform"] == "CPU" else "")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument(
        "--sizes", default="7308,44000", help="bead counts, comma separated (default %(default)s)"
    )
    ap.add_argument("--models", default="softening,elastic", help="softening, elastic (default %(default)s)")
    ap.add_argument("--steps", type=int, default=300, help="steps per timing (default %(default)s)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument(
        "--threads", default="1,2", help="CPU threads for OpenMM CPU and LAMMPS (default %(default)s)"
    )
    ap.add_argument("--platforms", default="CPU,OpenCL,CUDA,HIP", help="OpenMM platforms to time")
    ap.add_argument("--precisions", default="single,mixed")
    ap.add_argument(
        "--no-custom",
        dest="custom",
        action="store_false",
        help="skip the run.forces = 'custom' timing (the Custom forces on the CPU platform)",
    )
    ap.add_argument("--driver", action="store_true", help="also time Simulation + WallReporter (1 thread)")
    ap.add_argument(
        "--no-lammps",
        dest="lammps",
        action="store_false",
        help="time OpenMM only (no agreement check, no ratio): e.g. on a GPU machine without lammps",
    )
    ap.add_argument("--no-floor", dest="floor", action="store_false", help="skip the floor of a step")
    ap.add_argument("--floor-only", action="store_true", help="only the floor (no LAMMPS, no platforms)")
    ap.add_argument("--csv", default="out/bench_throughput.csv")
    args = ap.parse_args(argv)
    if args.floor_only:
        args.floor, args.lammps = True, False
    args.threads = [int(t) for t in args.threads.split(",")]
    args.platforms = args.platforms.split(",")
    args.precisions = args.precisions.split(",")
    models = args.models.split(",")
    if args.lammps and lammps_model.lammps_available():
        raise SystemExit(f"LAMMPS is needed: {lammps_model.lammps_available()}")
    print(
        f"compiled shell force: {'built' if plugin.AVAILABLE else 'not available: ' + plugin.REASON}; "
        f"OpenMM {openmm.__version__}; {os.cpu_count()} cores; load average {os.getloadavg()[0]:.2f}",
        flush=True,
    )
    rows, floor_rows = [], []
    for n in [int(s) for s in args.sizes.split(",")]:
        for model in models:
            plasticity = MODELS[model]
            auto = build_system(shell_scene(n, plasticity, "auto"))
            custom = build_system(shell_scene(n, plasticity, "custom")) if args.custom else None
            nb = auto.lattice.n_beads
            head = f"\n{nb} beads (R0 = 10, L0 = {auto.scene.shell.length:.1f}), {model}"
            cfgs = configurations(args) if not args.floor_only else []
            with tempfile.TemporaryDirectory() as tmp:
                if args.lammps:
                    builts = {"auto": auto} | ({"custom": custom} if custom else {})
                    agree = check_agreement(builts, Path(tmp) / "check")
                    worst = max(agree.values())
                    print(
                        f"{head}: OpenMM ({', '.join(builts)}) and LAMMPS agree on every term "
                        f"(worst relative {worst:.0e})",
                        flush=True,
                    )
                    job = lammps_model.write_model(auto, Path(tmp) / "run")
                else:
                    print(f"{head}, OpenMM only", flush=True)
                systems = {
                    "auto": auto.system,
                    "auto+driver": auto.system,
                    "custom": custom.system if custom else None,
                }
                results = {label(c): [] for c in cfgs}
                for _ in range(args.repeats):
                    for c in cfgs:
                        if c["engine"] == "lammps":
                            with wait_policy(c["variant"]):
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
                            results[label(c)].append(
                                time_openmm(
                                    auto,
                                    systems[c["variant"]],
                                    c["platform"],
                                    props,
                                    args.steps,
                                    driver="driver" in c["variant"],
                                )
                            )
            # LAMMPS at each thread count: the faster policy (by median), which OpenMM is compared with
            lmp = {}
            for th in args.threads:
                cands = [results[label(c)] for c in cfgs if c["engine"] == "lammps" and c["threads"] == th]
                if cands:
                    lmp[th] = max(cands, key=lambda v: np.median([r[0] for r in v]))
            if cfgs:
                print(f"load average {os.getloadavg()[0]:.2f}, {args.steps} steps x {args.repeats} repeats")
                print(
                    f"{'configuration':34s} {'steps/s':>8s} {'best':>7s} {'bead-steps/s':>12s} "
                    f"{'CPU ms/step':>11s} {'vs LAMMPS':>9s} {'best/best':>9s}  repeats"
                )
            for c in cfgs:
                v = results[label(c)]
                sps, best = float(np.median([r[0] for r in v])), float(max(r[0] for r in v))
                cpu = float(np.median([r[1] for r in v])) * 1e3
                th = (c["threads"] if c["threads"] in lmp else max(lmp)) if lmp else None
                ratio = sps / np.median([r[0] for r in lmp[th]]) if lmp else float("nan")
                ratio_best = best / max(r[0] for r in lmp[th]) if lmp else float("nan")
                print(
                    f"{label(c):34s} {sps:8.0f} {best:7.0f} {sps * nb:12.3g} {cpu:11.3f} {ratio:9.2f} "
                    f"{ratio_best:9.2f}  " + " ".join(f"{r[0]:.0f}" for r in v),
                    flush=True,
                )
                rows.append(
                    {
                        "n_beads": nb,
                        "model": model,
                        "configuration": label(c),
                        "steps_per_s": sps,
                        "best_steps_per_s": best,
                        "bead_steps_per_s": sps * nb,
                        "cpu_ms_per_step": cpu,
                        "ratio_to_lammps": ratio,
                        "best_ratio_to_lammps": ratio_best,
                        "lammps_threads_compared": th if th else "",
                        "load_average": os.getloadavg()[0],
                        "repeats": " ".join(f"{r[0]:.1f}" for r in v),
                    }
                )
            if args.floor:
                floor_rows += floor(auto, args.steps, args.repeats, args.threads)
    out = Path(args.csv)
    out.parent.mkdir(parents=True, exist_ok=True)
    for path, data in ((out, rows), (out.with_name(out.stem + "_floor.csv"), floor_rows)):
        if data:
            with open(path, "w", newline="") as fh:
                w = csv.DictWriter(fh, fieldnames=list(data[0]))
                w.writeheader()
                w.writerows(data)
            print(f"wrote {path}")
    print(f"load average {' '.join(f'{x:.2f}' for x in os.getloadavg())} on {os.cpu_count()} cores")


if __name__ == "__main__":
    main()
