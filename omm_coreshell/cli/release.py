"""``omm-coreshell release``."""

from __future__ import annotations

import sys
from pathlib import Path

from ..run.release import ReleaseError, ReleaseRun, read_release, release_run, release_scene
from .errors import guarded
from .options import count, positive


def add_arguments(p) -> None:
    """The arguments of ``omm-coreshell release``.

    Parameters
    ----------
    p : argparse.ArgumentParser
        The subcommand's parser; the arguments are added to it.
    """
    p.add_argument("source", help="a compression run folder, or a scene file (TOML) with a [release] table")
    p.add_argument(
        "--at",
        type=positive,
        help="L/L0 of the release (a run folder: required; a scene: overrides release.at)",
    )
    p.add_argument(
        "--time",
        type=positive,
        help="tau to follow after the release (a run folder: required; a scene: overrides release.time)",
    )
    p.add_argument(
        "--out", required=True, help="release folder to write (a scene: OUT/compression and OUT/release)"
    )
    p.add_argument("--platform", help="OpenMM platform by name (default: the scene's run.platform)")
    p.add_argument(
        "--report-interval", type=count, help="steps between rows of report.csv (default: the scene's)"
    )
    p.add_argument("--trajectory-interval", type=count, help="steps between frames (default: the scene's)")
    p.add_argument("--resume", action="store_true", help="continue the release in --out from its checkpoint")
    p.add_argument("--overwrite", action="store_true", help="replace what --out already holds")
    p.add_argument(
        "--no-analysis", action="store_true", help="do not fit the relaxation nor draw release.png"
    )


def main(args) -> int:
    """Run ``omm-coreshell release``, then (unless --no-analysis) analyze the release.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed arguments (:func:`add_arguments`).

    Returns
    -------
    int
        The exit status: 0 on success, 2 on bad input, 3 on a blow-up, 130 on Ctrl-C
        (:func:`~omm_coreshell.cli.errors.guarded`).
    """
    name = "omm-coreshell release"
    source = Path(args.source)
    intervals = {"report_interval": args.report_interval, "trajectory_interval": args.trajectory_interval}
    if source.is_dir() and not args.resume and (args.at is None or args.time is None):
        print(f"{name}: a run folder needs --at L/L0 and --time T", file=sys.stderr)
        return 2
    done = {}

    def action():
        if args.resume:
            folder = Path(args.out) if source.is_dir() else Path(args.out) / "release"
            out = ReleaseRun(
                None, None, folder, resume=True, platform=args.platform, progress=not args.quiet
            ).run()
            print(f"resumed: {read_release(out)['description']}")
        else:
            if source.is_dir():
                out, start = release_run(
                    source,
                    args.at,
                    args.time,
                    args.out,
                    overwrite=args.overwrite,
                    platform=args.platform,
                    progress=not args.quiet,
                    **intervals,
                )
            else:
                out, start = release_scene(
                    source,
                    args.out,
                    at=args.at,
                    time=args.time,
                    overwrite=args.overwrite,
                    platform=args.platform,
                    progress=not args.quiet,
                    **intervals,
                )
            print(start.describe())
        print(f"finished: {out}")
        done["out"] = out

    status = guarded(
        name,
        args.out,
        f"omm-coreshell release {args.source} --out {args.out} --resume",
        action,
        bad_input=(ReleaseError, FileNotFoundError),
    )
    if status or args.no_analysis:
        return status
    from ..analysis.relaxation import analyze_release

    out = done["out"]
    result = analyze_release(out)
    v_peak, t_peak = result["v_peak"], result["t_peak"]
    print(f"recoil: peak v = {v_peak:.4g} sigma/tau at t = {t_peak:.4g} tau after the release")
    print(str(result["fit"]))
    print(
        f"energy steps: {len(result['steps']['t'])}"
        + "".join(
            f"; t = {t:.4g} (drop {d:.3g})" for t, d in zip(result["steps"]["t"], result["steps"]["drop"])
        )
    )
    if result["untyings"] is not None:
        print(f"saggings untying (mode analysis): {len(result['untyings'])}")
    for note in result["notes"]:
        print(f"note: {note}")
    print(f"wrote {out / 'relax.csv'}, {out / 'energy_steps.csv'}, {out / 'release.png'}")
    return 0
