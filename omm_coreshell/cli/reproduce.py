"""``omm-coreshell reproduce EXPERIMENT``: the study's experiments at a size (omm_coreshell.study)."""

from __future__ import annotations

import json
import sys
import time as _time
from contextlib import nullcontext

from ..model.scene import SceneError, TOMLDecodeError, parse_toml, scene_from_dict
from ..study.experiments import EXPERIMENTS, ORDER, local_client, run_experiment
from ..study.scaling import cost, groups, points, similar_factor
from ..study.tables import SIZES
from .options import positive


def add_arguments(p) -> None:
    """The ``omm-coreshell reproduce`` arguments (also ``python scripts/reproduce.py``).

    Parameters
    ----------
    p : argparse.ArgumentParser
        The subcommand's parser; the arguments are added to it.
    """
    p.add_argument("experiment", help=f"one of {', '.join(ORDER)}; 'all' (cheapest first); or 'list'")
    p.add_argument("--size", choices=SIZES, default="scaled")
    p.add_argument(
        "--factor",
        type=positive,
        default=None,
        help="--size similar: the scale factor of R0, t, the gap and L0 (default 0.5; raised per "
        "experiment to keep the shortest buckling wavelength at 5 a0)",
    )
    p.add_argument("--out", help="output root (default runs/reproduce/SIZE)")
    p.add_argument("--publish", help="copy each figure and table here (e.g. docs/results)")
    p.add_argument(
        "--scheduler", help="a Dask scheduler address or file (default: a local cluster, one run at a time)"
    )
    p.add_argument("--platform", help="override run.platform of every scene (e.g. CUDA)")
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="a dotted scene change for every point, after the size's (repeatable): a less-scaled "
        "check, e.g. --set shell.L0=40 --set walls.target=0.85 (use another --out)",
    )
    p.add_argument("--no-pictures", action="store_true", help="no shell pictures in the response experiments")
    p.add_argument("--dry-run", action="store_true", help="print the scenes and their cost; run nothing")


def parse_set(items) -> dict:
    """Read ``--set KEY=VALUE`` items into scene changes.

    ['shell.L0=40', 'shell.plasticity=softening', 'dynamics.seed=2'] ->
    {'shell.L0': 40, 'shell.plasticity': 'softening', 'dynamics.seed': 2}: each value read as a TOML
    value (as a scene file would give it: 40 and 2 integers, 0.5 a float, true a bool), a bare word
    as a string; the scene checks the types.

    Parameters
    ----------
    items : iterable of str
        The ``KEY=VALUE`` strings.

    Returns
    -------
    dict
        Dotted scene key -> value.

    Raises
    ------
    SystemExit
        If an item has no ``=`` or no key.
    """
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise SystemExit(f"--set {item!r}: expected KEY=VALUE")
        try:
            out[key] = parse_toml(f"v = {value}")["v"]
        except TOMLDecodeError:
            out[key] = value
    return out


def main(args) -> int:
    """Run, list or dry-run the experiments.

    With one experiment named, its failure propagates as the exception; with 'all', the others go on.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed arguments (:func:`add_arguments`).

    Returns
    -------
    int
        The exit status: 0 on success, 1 if an experiment of 'all' failed, 2 on bad input (an unknown
        experiment, an invalid scene).
    """
    extra = parse_set(args.set)
    names = ORDER if args.experiment in ("all", "list") else [args.experiment]
    if any(n not in EXPERIMENTS for n in names):
        print(
            f"unknown experiment {args.experiment!r}; known: {', '.join(ORDER)}, all, list", file=sys.stderr
        )
        return 2
    specs = {}  # every scene of every size asked for, checked before anything runs
    try:
        for n in names:
            for size in SIZES if args.experiment == "list" else (args.size,):
                specs[n, size] = points(n, size, args.platform, extra, args.factor)
    except SceneError as exc:
        print(f"{n} ({size}): {exc}" + (" (after --set)" if extra else ""), file=sys.stderr)
        return 2
    if args.experiment == "list" or args.dry_run:
        for (n, size), spec_list in specs.items():
            c = cost(spec_list)
            scale = f", factor {similar_factor(n, args.factor):.3g}" if size == "similar" else ""
            print(f"{n:16s} {size:7s} {len(c['points'])} point(s), {c['bead_steps']:.3g} bead-steps{scale}")
            for r, spec in zip(c["points"], spec_list):
                g = "  ".join(f"{k} {v:.3g}" for k, v in groups(scene_from_dict(spec.tables)).items())
                if args.dry_run:
                    print(
                        f"    {r['label']:14s} {r['n_beads']:6d} beads {r['n_steps']:>11,d} steps  "
                        f"{json.dumps(spec.changes)}"
                    )
                    print(f"    {'':14s} {g}")
                elif spec is spec_list[0]:
                    print(f"    {spec.label}: {g}")
        return 0
    failed = []
    with nullcontext() if args.scheduler else local_client() as client:
        for n in names:
            t0 = _time.time()
            print(f"[{_time.strftime('%H:%M:%S')}] {n} ({args.size}) ...", flush=True)
            try:
                r = run_experiment(
                    n,
                    args.size,
                    args.out,
                    client=client,
                    scheduler=args.scheduler,
                    platform=args.platform,
                    publish=args.publish,
                    pictures=not args.no_pictures,
                    extra=extra,
                    factor=args.factor,
                )
            except Exception as exc:  # noqa: BLE001 - with 'all', one failure must not stop the others
                if len(names) == 1:
                    raise
                failed.append(n)
                print(f"[{_time.strftime('%H:%M:%S')}] {n} FAILED: {type(exc).__name__}: {exc}", flush=True)
                continue
            print(
                f"[{_time.strftime('%H:%M:%S')}] {n}: {_time.time() - t0:.0f} s; wrote "
                + ", ".join(str(f) for f in r["files"]),
                flush=True,
            )
    if failed:
        print(f"failed: {', '.join(failed)}", file=sys.stderr)
    return 1 if failed else 0
