"""Speed against accuracy: the price of each shortcut, measured against a converged reference run.

One small scene (a thin shell with softening plasticity over a core, compressed to L/L0 = 0.85)
is run once as the *reference* (dt = 2.5e-4 tau, half the base rate, CPU platform) and once per
*knob*, each knob changing one thing from the *base* (dt = 5e-4, v = -0.1, CPU, a0 = 1,
excluded volume from the start):

- ``dt``         the time step (2.5e-4 ... 2e-3 tau)
- ``rate``       the wall speed v (x2, x4 the base)
- ``platform``   Reference (double), CPU (mixed), OpenCL/CUDA single, mixed, double when present
- ``a0``         the lattice spacing (the same shell with fewer or more beads)
- ``ev_late``    excluded volume switched on only once two non-bonded beads come within 1.4 sigma
                 (checked every report; until then the System has no WCA force)

Cost: wall-clock and CPU seconds per 0.01 of L/L0.  Error, on bins of width 0.005 in L/L0 from
0.99 down to the target: ``F_err`` = RMS(F - F_ref) / max|F_ref| and ``EbEs_err`` = RMS of
(E_b/E_s - ref) / mean(ref); F is the moving wall's force.  NVE drift: from the reference run's
last state (deformed, in contact), VerletIntegrator for 1 tau at the knob's dt and platform,
walls at rest: the slope of E_total(t) per bead, epsilon/tau, and the RMS fluctuation of
E_total per bead.  Modes: omm_coreshell.analysis.modes.detect_modes at every report; the sequence is the
order in which each mode first appears (held for 3 reports), compared with the reference's.

``--stability`` also scans the largest stable time step against ks and kb, and ``--angles``
measures what each platform's precision does to straight angles (theta near pi).

Writes ``out/tradeoff/tradeoff.csv``, ``tradeoff.png`` (cost against error), ``stability.csv``,
``angles.csv``.  The default finishes in about 10 minutes on 2 cores.

    python scripts/bench_tradeoff.py                       # knobs, stability, angles
    python scripts/bench_tradeoff.py --knobs dt,rate --no-stability --no-angles
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import resource
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import openmm  # noqa: E402
from scipy.spatial import cKDTree  # noqa: E402

from omm_coreshell import WallReporter, build_system, make_context, replace, scene_from_dict  # noqa: E402
from omm_coreshell.run.platform import available_platforms  # noqa: E402

BASE = {
    "shell": {
        "R0": 4.0,
        "L0": 12.0,
        "ks": 2e5,
        "t": 0.23,
        "plasticity": "softening",
        "excluded_volume": True,
    },
    "core": {"R_in": 3.0},
    "walls": {"v": -0.1, "target": 0.85},
    "dynamics": {"temperature": 0.01, "friction": 1.0, "dt": 5e-4, "seed": 1},
}
BIN = 0.005


def _cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def _energy(ctx, group) -> float:
    return ctx.getState(getEnergy=True, groups={group}).getPotentialEnergy()._value


def contact_possible(x: np.ndarray, bonds: set, reach: float) -> bool:
    """True if two beads that share no bond are closer than ``reach``. x: shape=(n, 3) sigma."""
    pairs = cKDTree(x).query_pairs(reach, output_type="ndarray")
    return any((int(a), int(b)) not in bonds for a, b in pairs)


def compress(scene, platform="CPU", precision=None, ev_late=False, reach=1.4) -> dict:
    """Compress ``scene`` to walls.target; return the report arrays, costs and the final state.

    Reports every 0.0005 of L/L0: L/L0, F (moving wall, epsilon/sigma), E_s, E_b (epsilon)."""
    built = build_system(scene)
    dyn_built = build_system(replace(scene, **{"shell.excluded_volume": False})) if ev_late else built
    ctx = make_context(dyn_built, platform, precision)
    dt, L0 = scene.dynamics.dt, scene.shell.length
    driver = WallReporter.for_scene(built)
    interval = scene.walls.update_interval
    report = max(interval, int(round(0.0005 * L0 / (abs(scene.walls.v) * dt) / interval)) * interval)
    bonds = {tuple(sorted(p)) for p in built.lattice.bonds.tolist()}
    rows, labels, switched_at = [], [], None
    t_wall, t_cpu = time.perf_counter(), _cpu()
    step, n_steps, integ = 0, scene.n_steps, ctx.getIntegrator()
    g = dyn_built.groups
    blew_up = None
    while step < n_steps:
        driver.apply(ctx, dt, step * dt)
        try:
            integ.step(interval)
        except openmm.OpenMMException as exc:
            blew_up = f"step {step}: {str(exc).splitlines()[0][:60]}"
            break
        step += interval
        if step % report and step < n_steps:
            continue
        st = ctx.getState(getForces=True, groups={g["wall_moving"]})
        fz = st.getForces(asNumpy=True)._value[:, 2].sum()
        rows.append(
            (1 + scene.walls.v * step * dt / L0, -fz, _energy(ctx, g["stretch"]), _energy(ctx, g["bend"]))
        )
        x = ctx.getState(getPositions=True).getPositions(asNumpy=True)._value
        labels.append(_modes(x, built))
        if ev_late and switched_at is None:
            if contact_possible(x, bonds, reach):
                switched_at = rows[-1][0]
                full = make_context(built, platform, precision)
                s = ctx.getState(getPositions=True, getVelocities=True, getParameters=True)
                full.setPositions(s.getPositions())
                full.setVelocities(s.getVelocities())
                full.setTime(s.getTime())
                for k, v in s.getParameters().items():
                    full.setParameter(k, v)
                ctx, integ, g = full, full.getIntegrator(), built.groups
    wall, cpu = time.perf_counter() - t_wall, _cpu() - t_cpu
    final = ctx.getState(getPositions=True, getVelocities=True, getParameters=True)
    travel = 100 * (1 - scene.walls.target)
    arr = np.array(rows) if rows else np.full((1, 4), np.nan)
    return {
        "blew_up": blew_up,
        "modes": mode_sequence(arr[:, 0], labels) if rows else "",
        "L": arr[:, 0],
        "F": arr[:, 1],
        "Es": arr[:, 2],
        "Eb": arr[:, 3],
        "wall_s_per_pct": wall / travel,
        "cpu_s_per_pct": cpu / travel,
        "steps": n_steps,
        "n_beads": built.lattice.n_beads,
        "switched_at": switched_at,
        "final": final,
        "built": built,
    }


def _modes(x, built) -> str:
    """The modes of one frame, ';'-separated (omm_coreshell.analysis.modes), or '?' if the detector fails."""
    try:
        from omm_coreshell.analysis.modes import detect_modes

        c = built.scene.core
        return detect_modes(x, built.lattice, built.scene.shell.R0, c.R_in if c else None).label()
    except Exception:  # the detector is another module's; a failure must not stop the benchmark
        return "?"


def mode_sequence(L, labels, persist: int = 3) -> str:
    """The order in which modes first appear, each held for ``persist`` reports in a row:
    'name@L/L0>name@L/L0...'.  L: shape=(n,); labels: n ';'-separated mode sets."""
    sets = [set(x.split(";")) - {"", "?", "smooth"} for x in labels]
    seen, out = set(), []
    for i in range(len(sets)):
        for m in sorted(sets[i]):
            if m not in seen and all(m in sets[j] for j in range(i, min(i + persist, len(sets)))):
                seen.add(m)
                out.append(f"{m}@{L[i]:.3f}")
    return ">".join(out)


def same_order(a: str, b: str) -> bool:
    return [x.split("@")[0] for x in a.split(">") if x] == [x.split("@")[0] for x in b.split(">") if x]


def binned(L, y, edges):
    """Mean of y in each bin of L (bins from ``edges``); NaN where a bin is empty.
    L, y: shape=(n,); edges: shape=(m+1,); returns shape=(m,)."""
    idx = np.digitize(L, edges) - 1
    out = np.full(len(edges) - 1, np.nan)
    for k in range(len(out)):
        m = idx == k
        if m.any():
            out[k] = y[m].mean()
    return out


def errors(run, ref, target) -> dict:
    """F_err = RMS(F - F_ref)/max|F_ref|, EbEs_err = RMS(ratio - ratio_ref)/mean(ratio_ref),
    on common bins."""
    edges = np.arange(target, 0.99 + 1e-9, BIN)
    f, fr = binned(run["L"], run["F"], edges), binned(ref["L"], ref["F"], edges)
    r = binned(run["L"], run["Eb"] / np.maximum(run["Es"], 1e-12), edges)
    rr = binned(ref["L"], ref["Eb"] / np.maximum(ref["Es"], 1e-12), edges)
    ok = np.isfinite(f) & np.isfinite(fr) & np.isfinite(r) & np.isfinite(rr)
    return {
        "F_err": float(np.sqrt(np.mean((f[ok] - fr[ok]) ** 2)) / np.abs(fr[ok]).max()),
        "EbEs_err": float(np.sqrt(np.mean((r[ok] - rr[ok]) ** 2)) / np.abs(rr[ok]).mean()),
    }


def nve_drift(ref_run, scene, platform, precision, duration=1.0) -> dict:
    """Energy drift of VerletIntegrator from the reference run's final state, walls at rest.
    Returns drift (slope of E_total per bead, epsilon/tau) and rms (fluctuation of E_total per bead)."""
    built = build_system(scene)
    dt = scene.dynamics.dt
    nve = openmm.VerletIntegrator(dt)
    props = {"Precision": precision} if precision else {}
    ctx = openmm.Context(built.system, nve, openmm.Platform.getPlatformByName(platform), props)
    s = ref_run["final"]
    if built.lattice.n_beads != len(s.getPositions()):
        return {"drift": math.nan, "rms": math.nan}
    ctx.setPositions(s.getPositions())
    ctx.setVelocities(s.getVelocities())
    for k, v in s.getParameters().items():
        ctx.setParameter(k, v)
    n = int(round(duration / dt))
    chunk = max(1, n // 50)
    t, e = [], []
    for i in range(0, n + 1, chunk):
        st = ctx.getState(getEnergy=True)
        t.append(i * dt)
        e.append(st.getPotentialEnergy()._value + st.getKineticEnergy()._value)
        nve.step(chunk)
    e = np.array(e) / built.lattice.n_beads
    if not np.all(np.isfinite(e)):
        return {"drift": math.inf, "rms": math.inf}
    return {"drift": float(np.polyfit(t, e, 1)[0]), "rms": float(np.std(e))}


def knob_scenes(base, knobs, platforms) -> list[tuple[str, str, object, str, str | None, bool]]:
    """(knob, value, scene, platform, precision, ev_late) for every knob setting."""
    # a second seed: the run-to-run scatter of the thermostat, the floor of every error below
    out = [
        ("base", "base", base, "CPU", None, False),
        ("seed", "seed 2", replace(base, **{"dynamics.seed": 2}), "CPU", None, False),
    ]
    if "dt" in knobs:
        out += [
            ("dt", f"{dt:g}", replace(base, **{"dynamics.dt": dt}), "CPU", None, False)
            for dt in (2.5e-4, 1e-3, 2e-3)
        ]
    if "rate" in knobs:
        v = base.walls.v
        out += [
            ("rate", f"{f * v:g}", replace(base, **{"walls.v": f * v}), "CPU", None, False) for f in (2, 4)
        ]
    if "platform" in knobs:
        out.append(("platform", "Reference-double", base, "Reference", None, False))
        for gpu in ("CUDA", "OpenCL", "HIP"):
            if gpu in platforms:
                out += [
                    ("platform", f"{gpu}-{p}", base, gpu, p, False) for p in ("single", "mixed", "double")
                ]
    if "a0" in knobs:
        out += [("a0", f"{a:g}", replace(base, **{"shell.a0": a}), "CPU", None, False) for a in (0.8, 1.25)]
    if "ev_late" in knobs:
        out.append(("ev_late", "on at contact", base, "CPU", None, True))
    return out


def plot(rows, ax=None):
    """Cost (wall-clock s per 0.01 of L/L0) against the F error, one marker per knob setting;
    returns the Axes."""
    if ax is None:
        _, ax = plt.subplots(figsize=(6.5, 4.5))
    for knob in dict.fromkeys(r["knob"] for r in rows):
        sel = [r for r in rows if r["knob"] == knob and np.isfinite(r["F_err"]) and r["F_err"] > 0]
        ax.scatter([r["F_err"] for r in sel], [r["wall_s_per_pct"] for r in sel], label=knob)
        for r in sel:
            ax.annotate(
                r["value"],
                (r["F_err"], r["wall_s_per_pct"]),
                fontsize=7,
                xytext=(3, 3),
                textcoords="offset points",
            )
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("error of F(L/L0): RMS / max|F_ref|")
    ax.set_ylabel("cost: wall-clock s per 0.01 of L/L0")
    ax.legend(fontsize=8)
    return ax


# --------------------------------------------------------------------------- stability limits


def largest_stable_dt(ks, kb, dts, steps=2000, platform="CPU") -> float:
    """The largest dt of ``dts`` (ascending) below the first unstable one: Langevin at T* = 0.01 on a small
    shell (R0 = 4, L0 = 8) started undeformed with thermal velocities; unstable if an energy is not finite
    or the kinetic temperature exceeds 10 T* at any of 10 checks over ``steps`` steps."""
    best = math.nan
    for dt in dts:
        scene = scene_from_dict(
            {
                "shell": {"R0": 4.0, "L0": 8.0, "ks": ks, "kb": kb, "excluded_volume": True},
                "dynamics": {"temperature": 0.01, "dt": dt},
                "run": {"steps": steps},
            }
        )
        built = build_system(scene)
        ctx = make_context(built, platform)
        ok = True
        try:
            for _ in range(10):
                ctx.getIntegrator().step(steps // 10)
                st = ctx.getState(getEnergy=True)
                temp = 2 * st.getKineticEnergy()._value / (3 * built.lattice.n_beads)
                if not (math.isfinite(st.getPotentialEnergy()._value) and temp < 0.1):
                    ok = False
                    break
        except openmm.OpenMMException:
            ok = False
        if not ok:
            break
        best = dt
    return best


def stability(out: Path) -> list[dict]:
    dts = [2.5e-4, 5e-4, 7.5e-4, 1e-3, 1.25e-3, 1.5e-3, 2e-3, 2.5e-3, 3e-3, 4e-3, 5e-3, 7e-3, 1e-2]
    rows = []
    for ks, kb in [(2e4, 1e3), (2e5, 1e3), (2e6, 1e3), (2e5, 1e2), (2e5, 1e4), (2e5, 1e5)]:
        dt = largest_stable_dt(ks, kb, dts)
        # the fastest lattice mode: a bead between stiff springs, omega ~ sqrt(12 ks / m) (sampling._cause)
        omega = math.sqrt(12 * ks)
        rows.append({"ks": ks, "kb": kb, "largest_stable_dt": dt, "verlet_limit_2_over_omega": 2 / omega})
        print(
            f"  ks {ks:8.0e}  kb {kb:8.0e}  largest stable dt {dt:.2e}   2/sqrt(12 ks) = {2 / omega:.2e}",
            flush=True,
        )
    _write(out / "stability.csv", rows)
    return rows


def straight_angles(out: Path, platforms) -> list[dict]:
    """Theta recovered from E = kb (theta - pi)^2 / 2 on a 3-bead line bent by delta, per platform and
    precision;
    and the force on the end bead against the exact kb delta / a."""
    deltas = np.logspace(-6, -1, 11)
    configs = [("Reference", None), ("CPU", None)] + [
        (g, p) for g in ("CUDA", "OpenCL") if g in platforms for p in ("single", "mixed", "double")
    ]
    rows = []
    kb = 1e3
    for name, prec in configs:
        for d in deltas:
            s = openmm.System()
            for _ in range(3):
                s.addParticle(1.0)
            f = openmm.CustomAngleForce("0.5*kb*(theta - pi)^2; pi = 3.141592653589793")
            f.addGlobalParameter("kb", kb)
            f.addAngle(0, 1, 2, [])
            s.addForce(f)
            props = {"Precision": prec} if prec else {}
            ctx = openmm.Context(
                s, openmm.VerletIntegrator(1e-4), openmm.Platform.getPlatformByName(name), props
            )
            # a line along x, far from the origin (x ~ 10 sigma, as on a shell): the middle bead is off
            # the line by h
            h = math.tan(d / 2)
            ctx.setPositions([[10.0, 5.0, 3.0], [11.0, 5.0 + h, 3.0], [12.0, 5.0, 3.0]])
            st = ctx.getState(getEnergy=True, getForces=True)
            e = st.getPotentialEnergy()._value
            theta_err = abs(math.sqrt(max(2 * e / kb, 0.0)) - d)
            fy = st.getForces(asNumpy=True)._value[0, 1]
            exact = kb * d * math.cos(d / 2) / math.hypot(1.0, h)  # |dE/dtheta| / a on the end bead
            rows.append(
                {
                    "platform": name if prec is None else f"{name}-{prec}",
                    "delta": d,
                    "theta_abs_error": theta_err,
                    "force_rel_error": abs(abs(fy) - exact) / exact,
                }
            )
            del ctx
    _write(out / "angles.csv", rows)
    for cfg in dict.fromkeys(r["platform"] for r in rows):
        sel = [r for r in rows if r["platform"] == cfg]
        print(
            f"  {cfg:16s} "
            + "  ".join(
                f"d={r['delta']:.0e}: dtheta {r['theta_abs_error']:.1e} dF {r['force_rel_error']:.0e}"
                for r in sel[::3]
            ),
            flush=True,
        )
    return rows


def _write(path: Path, rows: list[dict]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--knobs", default="dt,rate,platform,a0,ev_late", help="comma separated; '' for none")
    ap.add_argument("--target", type=float, default=BASE["walls"]["target"], help="final L/L0")
    ap.add_argument("--L0", type=float, default=BASE["shell"]["L0"])
    ap.add_argument("--R0", type=float, default=BASE["shell"]["R0"])
    ap.add_argument("--no-stability", dest="stability", action="store_false")
    ap.add_argument("--no-angles", dest="angles", action="store_false")
    ap.add_argument("--out", default="out/tradeoff")
    args = ap.parse_args(argv)
    out = Path(args.out)
    platforms = available_platforms()
    base = scene_from_dict(BASE)
    base = replace(
        base,
        **{"walls.target": args.target, "shell.L0": args.L0, "shell.R0": args.R0, "core.R_in": args.R0 - 1.0},
    )
    rows = []
    if args.knobs:
        ref_scene = replace(base, **{"dynamics.dt": 2.5e-4, "walls.v": base.walls.v / 2})
        print(f"reference: dt 2.5e-4, v {ref_scene.walls.v:g}, {ref_scene.n_steps} steps", flush=True)
        ref = compress(ref_scene)
        print(
            f"  {ref['n_beads']} beads, {ref['wall_s_per_pct']:.2f} s per 0.01 of L/L0; modes {ref['modes']}",
            flush=True,
        )
        for knob, value, scene, plat, prec, late in knob_scenes(base, args.knobs.split(","), platforms):
            run = compress(scene, plat, prec, ev_late=late)
            if run["blew_up"]:
                print(f"  {knob:9s} {value:17s} unstable: {run['blew_up']}", flush=True)
                rows.append(
                    {
                        "knob": knob,
                        "value": value,
                        "platform": plat + (f"-{prec}" if prec else ""),
                        "dt": scene.dynamics.dt,
                        "v": scene.walls.v,
                        "a0": scene.shell.a0,
                        "n_beads": run["n_beads"],
                        "steps": run["steps"],
                        "wall_s_per_pct": math.inf,
                        "cpu_s_per_pct": math.inf,
                        "F_err": math.inf,
                        "EbEs_err": math.inf,
                        "nve_drift_per_bead": math.inf,
                        "nve_rms_per_bead": math.inf,
                        "ev_switched_at_L_over_L0": f"unstable at {run['blew_up']}",
                        "modes": "",
                        "same_mode_order": False,
                    }
                )
                continue
            err = errors(run, ref, scene.walls.target)
            drift = (
                nve_drift(ref, scene, plat, prec)
                if knob in ("base", "dt", "platform")
                else {"drift": math.nan, "rms": math.nan}
            )
            row = {
                "knob": knob,
                "value": value,
                "platform": plat + (f"-{prec}" if prec else ""),
                "dt": scene.dynamics.dt,
                "v": scene.walls.v,
                "a0": scene.shell.a0,
                "n_beads": run["n_beads"],
                "steps": run["steps"],
                "wall_s_per_pct": run["wall_s_per_pct"],
                "cpu_s_per_pct": run["cpu_s_per_pct"],
                **err,
                "nve_drift_per_bead": drift["drift"],
                "nve_rms_per_bead": drift["rms"],
                "ev_switched_at_L_over_L0": run["switched_at"] if late else "",
                "modes": run["modes"],
                "same_mode_order": same_order(run["modes"], ref["modes"]),
            }
            rows.append(row)
            print(
                f"  {knob:9s} {value:17s} {row['wall_s_per_pct']:7.2f} s/%  F_err {err['F_err']:.3f}  "
                f"EbEs_err {err['EbEs_err']:.3f}  NVE drift {drift['drift']:.2e}  rms {drift['rms']:.2e}"
                + (f"  (WCA on at L/L0 = {run['switched_at']:.3f})" if late and run["switched_at"] else "")
                + f"  modes {run['modes']} ({'same order' if row['same_mode_order'] else 'DIFFERENT order'})",
                flush=True,
            )
        rows.append(
            {
                "knob": "reference",
                "value": "reference",
                "platform": "CPU",
                "dt": ref_scene.dynamics.dt,
                "v": ref_scene.walls.v,
                "a0": ref_scene.shell.a0,
                "n_beads": ref["n_beads"],
                "steps": ref["steps"],
                "wall_s_per_pct": ref["wall_s_per_pct"],
                "cpu_s_per_pct": ref["cpu_s_per_pct"],
                "F_err": 0.0,
                "EbEs_err": 0.0,
                "nve_drift_per_bead": math.nan,
                "nve_rms_per_bead": math.nan,
                "ev_switched_at_L_over_L0": "",
                "modes": ref["modes"],
                "same_mode_order": True,
            }
        )
        _write(out / "tradeoff.csv", rows)
        ax = plot(rows[:-1])
        ax.figure.tight_layout()
        ax.figure.savefig(out / "tradeoff.png", dpi=120)
        np.savez(out / "reference_curves.npz", **{k: ref[k] for k in ("L", "F", "Es", "Eb")})
    if args.stability:
        print("largest stable time step (Langevin, T* = 0.01, CPU):", flush=True)
        stability(out)
    if args.angles:
        print("straight angles: error of theta and of the force near theta = pi:", flush=True)
        straight_angles(out, platforms)
    print(f"wrote {out}/; load average {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
