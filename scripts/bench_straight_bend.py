"""The bending force near a straight angle: OpenMM's CustomAngleForce against the package's
CustomCompoundBondForce with theta = atan2(|a x b|, a.b) (model.forces.bending_compound_expression),
on every platform and precision present.

A 3-bead line (bond length a = 1) bent by delta from straight, far from the origin (x ~ 10 sigma, as
on a shell), rest angle theta0 = pi: the force on the end bead against the exact kb*delta/a.  The
positions are rounded to float32 first in single and mixed precision (what those kernels hold)
and the exact value is computed (numpy, double, atan2) from the rounded positions, so the figures
are the kernels' error, not the rounding of the input (the rounding alone moves theta by ~1e-6 rad
at x ~ 10, whichever form; a triple bent by 1e-7 is straight in float32 there: "n/a").

    .venv/bin/python scripts/bench_straight_bend.py [--out out/straight_bend.csv]
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

import numpy as np
import openmm

from omm_coreshell.model.forces import bending_compound_expression, bending_expression

KB = 1e3
DELTAS = [1e-7, 1e-6, 1e-5, 1e-4, 3e-4, 1e-3, 1e-2, 1e-1]


def configs() -> list[tuple[str, str | None]]:
    names = [openmm.Platform.getPlatform(i).getName() for i in range(openmm.Platform.getNumPlatforms())]
    out = [("Reference", None), ("CPU", None)]
    for gpu in ("CUDA", "OpenCL", "HIP"):
        if gpu in names:
            out += [(gpu, p) for p in ("single", "mixed", "double")]
    return out


def triple(delta: float, single: bool) -> np.ndarray:
    """A line along a skew direction (every cross-product component nonzero), bent by delta."""
    u = np.array([1.0, 0.4, -0.3])
    u /= np.linalg.norm(u)
    w = np.cross(u, [0.2, -0.5, 1.0])
    w /= np.linalg.norm(w)
    centre = np.array([10.0, 5.0, 3.0])
    half = (np.pi - delta) / 2  # the half angle at the vertex
    x = np.array(
        [centre - u * np.sin(half) - w * np.cos(half), centre, centre + u * np.sin(half) - w * np.cos(half)]
    )
    return x.astype(np.float32).astype(np.float64) if single else x


def exact_end_force(x: np.ndarray, theta0: float) -> float:
    a, b = x[0] - x[1], x[2] - x[1]
    theta = np.arctan2(np.linalg.norm(np.cross(a, b)), a @ b)
    return KB * abs(theta - theta0) / np.linalg.norm(a)


def force_of(form: str, platform: str, precision: str | None):
    system = openmm.System()
    for _ in range(3):
        system.addParticle(1.0)
    if form == "angle":
        f = openmm.CustomAngleForce(bending_expression("none"))
        f.addPerAngleParameter("theta0")
        f.addAngle(0, 1, 2, [np.pi])
    else:
        f = openmm.CustomCompoundBondForce(3, bending_compound_expression("none"))
        f.addPerBondParameter("theta0")
        f.addBond([0, 1, 2], [np.pi])
    f.addGlobalParameter("shell_kb", KB)
    system.addForce(f)
    props = {"Precision": precision} if precision else {}
    ctx = openmm.Context(
        system, openmm.VerletIntegrator(1e-4), openmm.Platform.getPlatformByName(platform), props
    )

    def end_force(x):
        ctx.setPositions(x)
        return np.linalg.norm(ctx.getState(getForces=True).getForces(asNumpy=True)._value[0])

    return end_force


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="out/straight_bend.csv")
    args = ap.parse_args(argv)
    rows = []
    for platform, precision in configs():
        label = platform if precision is None else f"{platform}-{precision}"
        for form in ("angle", "compound"):
            end_force = force_of(form, platform, precision)
            errs = []
            for d in DELTAS:
                x = triple(d, precision in ("single", "mixed"))
                exact = exact_end_force(x, np.pi)
                got = end_force(x)
                err = abs(got - exact) / exact if exact > 0 else float("nan")
                errs.append(err)
                rows.append(
                    {
                        "platform": label,
                        "form": form,
                        "delta": d,
                        "force": got,
                        "exact": exact,
                        "rel_error": err,
                    }
                )
            print(
                f"{label:16s} {form:8s} "
                + "  ".join(
                    f"{d:.0e}:{e:8.1e}" if e == e else f"{d:.0e}:     n/a" for d, e in zip(DELTAS, errs)
                ),
                flush=True,
            )
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with open(out, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


if __name__ == "__main__":
    main()
