"""The hostile-input sweep of issue 19, counted: every case of tests/hostile.py run through the
command line in-process, each judged refused, ok, recovered, failed-run, traceback or lost.

    .venv/bin/python scripts/hostile_sweep.py            # every table, every value (a few minutes)
    .venv/bin/python scripts/hostile_sweep.py --quick    # the default test tier's cases only
    .venv/bin/python scripts/hostile_sweep.py --list     # and print every case that is not refused

It prints one line per table and the totals: tried, refused cleanly, ok, recovered, failed-run
(a blow-up reported as one, exit 3), tracebacks and data lost (exit 0 with rows, frames or positions
wrong), and the cases that were tracebacks or lost.  Exit status 1 if there was any.
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

import hostile as hs  # noqa: E402 - tests/ on the path first


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="the default test tier's cases only")
    ap.add_argument("--list", action="store_true", help="print every case that was not refused")
    args = ap.parse_args()
    values = hs.QUICK_VALUES if args.quick else {**hs.QUICK_VALUES, **hs.MORE_VALUES}
    commands = ("resume",) if args.quick else tuple(hs.DAMAGE_COMMANDS)
    t0 = time.time()
    root = Path(tempfile.mkdtemp(prefix="hostile-"))
    tables: dict[str, list] = {}
    try:
        base = hs.make_base_run(root / "base")
        scene = root / "tiny.toml"
        scene.write_text(hs.scene_text(hs.TINY))

        keys = tables["scene keys"] = []
        for key in hs.scene_keys():
            for value in values.values():
                keys.append(hs.scene_key_case(hs.fresh(root, "k"), key, value))

        files = tables["garbage files"] = []
        for case, argv in hs.garbage_file_cases(hs.fresh(root, "g"), base):
            files.append(hs.judge(hs.Result(case, *hs.call(argv))))

        options = tables["options"] = []
        for case, argv in hs.option_cases(hs.fresh(root, "opt"), scene, base, values):
            shutil.rmtree(root / "opt" / "o", ignore_errors=True)
            if "SRC" in case:  # these would write into the run folder: give them a copy
                src = root / "src"
                shutil.rmtree(src, ignore_errors=True)
                shutil.copytree(base, src)
                argv = [src / Path(a).relative_to(base) if str(a).startswith(str(base)) else a for a in argv]
            options.append(hs.judge(hs.Result(case, *hs.call(argv))))

        damaged = tables["damaged run folders"] = []
        for command in commands:
            for name in hs.DAMAGED_FILES:
                for how in hs.DAMAGES:
                    damaged.append(hs.damage_case(hs.fresh(root, "d"), base, name, how, command))
    finally:
        shutil.rmtree(root, ignore_errors=True)

    every = [r for results in tables.values() for r in results]
    keys_ = ("tried", "refused", "ok", "recovered", "failed-run", "stopped", "traceback", "lost")
    print(f"{'table':22s}" + "".join(f"{k:>11s}" for k in keys_))
    for name, results in [*tables.items(), ("all", every)]:
        c = hs.counts(results)
        print(f"{name:22s}" + "".join(f"{c[k]:11d}" for k in keys_))
    print(f"({time.time() - t0:.0f} s; {'quick' if args.quick else 'exhaustive'} tables)")
    shown = [r for r in every if r.outcome in ("traceback", "lost") or args.list and r.outcome != "refused"]
    for r in shown:
        print(f"  {r.outcome:10s} {r.case}: {r.why[:200]}")
    return 1 if any(r.outcome in ("traceback", "lost") for r in every) else 0


if __name__ == "__main__":
    sys.exit(main())
