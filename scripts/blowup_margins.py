"""How near real runs come to the blow-up bounds (run/sampling.py, docs/reliability.md).

Runs healthy scenes (the demo, a hot shell, fast compressions) and scenes that blow up, and prints
for each the largest ratio to each bound over its reports: kinetic temperature / T_max, fastest
bead / v_max, energy per bead / e_max (the group nearest its bound), or where and in what it blew
up.  A healthy run is also run at half the time step: its mean temperature and largest wall force
must agree (it is then integrated well, whatever the bounds say).

    python scripts/blowup_margins.py            # the small cases, about 3 minutes on 2 cores
    python scripts/blowup_margins.py --demo     # and the demo (1,786 beads, 80,000 steps)
    python scripts/blowup_margins.py --thick    # and docs/analysis.md's t = 1.5 shell at dt = 2.5e-4
                                                # against 1e-4 (1,700 beads, 5 minutes)
"""

from __future__ import annotations

import argparse
import math
import os
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

from omm_coreshell.model.scene import load_scene, replace, scene_from_dict
from omm_coreshell.run import sampling
from omm_coreshell.run.runner import Run

TINY = {
    "shell": {"R0": 3.0, "L0": 10.0, "t": 0.23},
    "core": {"R_in": 2.0},
    "walls": {"v": -0.1, "target": 0.95},
    "dynamics": {"temperature": 0.01, "dt": 5e-4, "seed": 3},
    "run": {
        "platform": "CPU",
        "report_interval": 50,
        "trajectory_interval": 10000,
        "checkpoint_interval": 1000,
    },
}

HEALTHY = {
    "tiny, T* = 0.01, v = -0.1": {},
    "hot: T* = 10": {"dynamics.temperature": 10.0, "walls.target": 0.98},
    "hot: T* = 40": {"dynamics.temperature": 40.0, "walls.target": 0.98},
    "fast: v = -1": {"walls.v": -1.0, "walls.target": 0.8},
    "fast: v = -3": {"walls.v": -3.0, "walls.target": 0.7},
    "thick t = 2.3, v = -0.5": {"shell.t": 2.3, "walls.v": -0.5, "walls.target": 0.85},
}
BLOWUPS = {
    "shell.t = 1e10": {"shell.t": 1e10},
    "dynamics.temperature = 1e10": {"dynamics.temperature": 1e10},
    "dt = 2.2e-3 (1.2 x the limit)": {"dynamics.dt": 2.2e-3},
    "dt = 1.9e-3 (1.04 x the limit)": {"dynamics.dt": 1.9e-3},
}


class _Recorder:
    """Wraps BlowupCheck.check: the largest ratio to each bound over a run."""

    def __init__(self):
        self.max = {}
        self._orig = sampling.BlowupCheck.check
        rec = self

        def check(self, s):
            b, n = self.bounds, self._n
            T = 2.0 * s.kinetic / (3 * n)
            ratios = {"T/T_max": T / b.T_max}
            if s.velocities is not None:
                ratios["v/v_max"] = float(np.sqrt((s.velocities**2).sum(axis=1)).max()) / b.v_max
            e = {g: s.energies.get(g, 0.0) / n / bound for g, bound in b.e_max.items()}
            g = max(e, key=e.get)
            ratios["e/e_max"] = e[g]
            ratios["e group"] = g
            for k, v in ratios.items():
                if k == "e group":
                    continue
                if math.isfinite(v) and v > rec.max.get(k, -1.0):
                    rec.max[k] = v
                    if k == "e/e_max":
                        rec.max["e group"] = g
            return rec._orig(self, s)

        sampling.BlowupCheck.check = check

    def close(self):
        sampling.BlowupCheck.check = self._orig


def _thick(dt):
    """docs/analysis.md's thicker shell (t = 1.5, R0 = 8, L0 = 30, R_in = 5, v = -0.2) to L/L0 = 0.9."""
    return scene_from_dict(
        {
            "shell": {"R0": 8.0, "L0": 30.0, "t": 1.5},
            "core": {"R_in": 5.0},
            "walls": {"v": -0.2, "target": 0.9},
            "dynamics": {"temperature": 0.01, "dt": dt, "seed": 1},
            "run": {
                "platform": "CPU",
                "report_interval": int(round(0.05 / dt)),
                "trajectory_interval": 1000000,
                "checkpoint_interval": 1000000,
            },
        }
    )


def _run(scene, out):
    rec = _Recorder()
    try:
        Run(scene, out, progress=False, overwrite=True).run()
        result = "finished"
    except sampling.SimulationBlowup as exc:
        result = f"blew up at step {exc.step} in {exc.term}"
    finally:
        rec.close()
    return result, rec.max


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--demo", action="store_true", help="also the demo scene")
    parser.add_argument("--thick", action="store_true", help="also the t = 1.5 shell of docs/analysis.md")
    args = parser.parse_args(argv)
    print(f"load average {os.getloadavg()[0]:.2f}")
    tmp = Path(tempfile.mkdtemp(prefix="blowup_margins_"))
    cases = [(k, replace(scene_from_dict(TINY), **v), True) for k, v in HEALTHY.items()]
    if args.demo:
        cases.insert(0, ("demo", load_scene(Path(__file__).parents[1] / "systems" / "demo.toml"), False))
    if args.thick:
        for dt in (2.5e-4, 1e-4):
            cases.append((f"t = 1.5, v = -0.2, dt = {dt:g}", _thick(dt), False))
    cases += [(k, replace(scene_from_dict(TINY), **v), False) for k, v in BLOWUPS.items()]
    for i, (name, scene, halve) in enumerate(cases):
        result, m = _run(scene, tmp / f"c{i}")
        line = (
            f"{name:32s} {result:38s} T/T_max {m.get('T/T_max', math.nan):.3g}  v/v_max "
            f"{m.get('v/v_max', math.nan):.3g}  e/e_max {m.get('e/e_max', math.nan):.3g} "
            f"({m.get('e group', '')})"
        )
        if halve and result == "finished":
            a = pd.read_csv(tmp / f"c{i}" / "report.csv")
            half = replace(scene, **{"dynamics.dt": scene.dynamics.dt / 2, "run.report_interval": 100})
            r2, _ = _run(half, tmp / f"c{i}h")
            b = pd.read_csv(tmp / f"c{i}h" / "report.csv")
            line += (
                f"  | dt/2: {r2}, mean T {a['temperature'].mean():.4g} vs {b['temperature'].mean():.4g}, "
                f"max F_wall {a['F_wall'].max():.4g} vs {b['F_wall'].max():.4g}"
            )
        if not halve and result == "finished":
            a = pd.read_csv(tmp / f"c{i}" / "report.csv")
            k = a["F_wall"].idxmax()
            line += (
                f"  | max T {a['temperature'].max():.4g}, max F_wall {a['F_wall'][k]:.4g} "
                f"at L/L0 {a['L_over_L0'][k]:.4g}"
            )
        print(line, flush=True)


if __name__ == "__main__":
    main()
