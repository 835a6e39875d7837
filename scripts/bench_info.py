"""How good is ``omm-coreshell info``'s wall-time estimate?  Estimate a short run, then run it.

For a scene (default ``systems/demo.toml``) and a step count (default 20,000), this calls
``omm_coreshell.run.estimate.estimate`` (the function behind ``omm-coreshell info``), then runs the
same steps for real with the package's runner (``Run(scene, tmp, steps=N)``, its report, trajectory
and checkpoints included) and prints both times, their ratio (measured / estimated; the estimate
is meant to be within a factor of 2) and the load average before and after (the machine may be
shared: the ratio moves with the load).  ``--repeats`` alternates estimate and run.

    python scripts/bench_info.py
    python scripts/bench_info.py systems/demo.toml --steps 20000 --repeats 2
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

from omm_coreshell import Run, load_scene
from omm_coreshell.run.estimate import estimate


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("scene", nargs="?", default="systems/demo.toml")
    p.add_argument("--steps", type=int, default=20000)
    p.add_argument("--repeats", type=int, default=1)
    args = p.parse_args()
    scene = load_scene(args.scene)
    worst = 1.0
    for k in range(args.repeats):
        load0 = os.getloadavg()
        est = estimate(scene, steps=args.steps)
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            Run(scene, Path(tmp) / "run", steps=args.steps, progress=False).run()
            measured = time.perf_counter() - t0
        load1 = os.getloadavg()
        ratio = measured / est.seconds
        worst = max(worst, ratio, 1 / ratio)
        print(
            f"repeat {k + 1}: {args.scene}, {args.steps:,} steps on {est.platform} ({est.forces} forces): "
            f"info estimates {est.seconds:.1f} s ({est.rate:,.0f} steps/s), the run took {measured:.1f} s "
            f"({args.steps / measured:,.0f} steps/s); measured / estimated = {ratio:.2f}; "
            f"load average {load0[0]:.2f} before, {load1[0]:.2f} after"
        )
    print(f"worst factor: {worst:.2f} ({'within' if worst <= 2 else 'NOT within'} a factor of 2)")
    return 0 if worst <= 2 else 1


if __name__ == "__main__":
    raise SystemExit(main())
