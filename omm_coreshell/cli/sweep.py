"""``omm-coreshell sweep``."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from ..sweep.execute import point_status, run_sweep
from ..sweep.spec import SweepError, load_sweep
from .errors import EX_TEMPFAIL
from .options import at_most, positive


def add_arguments(p) -> None:
    """The options of ``omm-coreshell sweep``.

    Parameters
    ----------
    p : argparse.ArgumentParser
        The subcommand's parser; the arguments are added to it.
    """
    p.add_argument(
        "sweep",
        help="sweep file (TOML): a base scene and the axes to vary; or the name of a shipped one "
        "(omm-coreshell scenes lists them)",
    )
    p.add_argument("--out", required=True, help="sweep folder: one run folder per point (created if absent)")
    p.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run on an existing Dask cluster: the scheduler's address (tcp://host:8786) or its "
        "scheduler file (default: a LocalCluster on this machine)",
    )
    p.add_argument(
        "--workers",
        type=at_most(4096),
        help="LocalCluster worker processes (default: one per core, at most one per point to run)",
    )
    p.add_argument(
        "--threads-per-run",
        type=at_most(4096),
        help="OpenMM CPU threads of each run (default: cores // concurrent runs on the host)",
    )
    p.add_argument(
        "--skip-failed",
        action="store_true",
        help="leave points that failed before alone (default: retry them)",
    )
    p.add_argument(
        "--dry-run", action="store_true", help="list the points, their folders and status; run nothing"
    )
    p.add_argument(
        "--max-hours",
        type=positive,
        metavar="H",
        help="stop cleanly before H hours (a batch job's limit): running points checkpoint and stop, "
        "the command exits with 75 (EX_TEMPFAIL); the same command again resumes them",
    )


def main(args) -> int:
    """``omm-coreshell sweep``: run every point of the sweep file (or list them with --dry-run).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed arguments (:func:`add_arguments`).

    Returns
    -------
    int
        The exit status: 0 when every point finished (or after --dry-run), 1 when some failed, 2 on a bad
        sweep file, a bad --max-hours or an unreachable Dask cluster, 75 when the time limit stopped
        points (run the same command again to resume), 130, 143 or 129 on SIGINT, SIGTERM or SIGHUP.
    """
    try:
        sweep = load_sweep(args.sweep)
    except SweepError as exc:
        print(f"omm-coreshell sweep: {exc}", file=sys.stderr)
        return 2
    out = Path(args.out)
    if args.dry_run:
        listed = set()
        for p in sweep.points:
            if p.name in listed:  # the same scene as an earlier point: the run runs it once
                print(f"{p.name}  (the same scene as above)  {json.dumps(p.params)}")
                continue
            listed.add(p.name)
            status = "invalid" if p.scene is None else point_status(out / p.name)
            print(f"{p.name}  {status:11s}  {json.dumps(p.params)}" + (f"  {p.error}" if p.error else ""))
        return 0
    try:
        results = run_sweep(
            sweep,
            out,
            scheduler=args.scheduler,
            n_workers=args.workers,
            threads_per_run=args.threads_per_run,
            retry_failed=not args.skip_failed,
            progress=not args.quiet,
            max_hours=args.max_hours,
        )
    except ValueError as exc:  # a bad --max-hours
        print(f"omm-coreshell sweep: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:  # Ctrl-C, SIGTERM or SIGHUP
        from ..run.signals import exit_status

        print(
            f"\nomm-coreshell sweep: {exc or 'stopped by SIGINT'}; run the same command again to resume",
            file=sys.stderr,
        )
        return exit_status(exc)
    except (OSError, TimeoutError) as exc:  # e.g. no scheduler at --scheduler
        print(f"omm-coreshell sweep: cannot reach the Dask cluster: {exc}", file=sys.stderr)
        return 2
    n_failed = sum(r["status"] == "failed" for r in results)
    n_stopped = sum(r["status"] == "interrupted" for r in results)
    if n_stopped:
        print(
            f"omm-coreshell sweep: the time limit of {args.max_hours:g} h was reached; {n_stopped} points "
            f"stopped, checkpointed or not started; run the same command again to resume",
            file=sys.stderr,
        )
        return EX_TEMPFAIL
    print(
        f"{len(results) - n_failed} of {len(results)} points finished in {out}; "
        f"tabulate them with: omm-coreshell collect {out}"
    )
    return 1 if n_failed else 0
