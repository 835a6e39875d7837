"""The command line: ``omm-coreshell run SCENE --out DIR`` and friends.

Each subcommand is ``parse_args()``, ``main(args)``; ``entry_point()`` is what
``[project.scripts]`` registers.
"""
from __future__ import annotations

import argparse
import sys

__all__ = ["parse_args", "main", "entry_point"]


def _parser(command: str | None = None) -> argparse.ArgumentParser:
    """The parser; ``command`` is the subcommand whose own options are added (its module imported)."""
    p = argparse.ArgumentParser(
        prog="omm-coreshell",
        description="Simulate a thin cylindrical shell compressed over a rigid core, in OpenMM. "
                    "All quantities are in reduced Lennard-Jones units (sigma, epsilon, m, tau).")
    from . import __version__
    p.add_argument("--version", action="version", version=f"omm-coreshell {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    r = sub.add_parser("run", help="run a scene into a run folder",
                       description="Build the shell of SCENE and compress it (Langevin dynamics), writing "
                                   "report.csv, trajectory.dcd, topology.pdb, system.xml, scene.toml, "
                                   "checkpoint.chk and status.json into --out.")
    r.add_argument("scene", nargs="?", help="scene file (TOML); optional with --resume, which then uses "
                                            "the run folder's own scene.toml")
    r.add_argument("--out", required=True, help="run folder to write (created if absent)")
    r.add_argument("--steps", type=int, help="total number of steps of the run (default: until walls.target)")
    r.add_argument("--platform", help="OpenMM platform by name: Reference, CPU, CUDA or OpenCL "
                                      "(default: the scene's run.platform)")
    r.add_argument("--resume", action="store_true",
                   help="continue the run in --out from its last checkpoint; rows and frames written after "
                        "the checkpoint are dropped and written again")
    r.add_argument("--overwrite", action="store_true", help="replace a run that --out already holds")
    r.add_argument("--quiet", action="store_true", help="no progress bar")

    # The other subcommands' options live in their modules; only the one being run is imported, so
    # that `--help` and `run` do not pay for pandas, matplotlib and scipy.
    import importlib
    for name, (module, help_, description) in _SUBCOMMANDS.items():
        sp = sub.add_parser(name, help=help_, description=description)
        if name == command:
            importlib.import_module(f".{module}", __package__).add_arguments(sp)
    return p


def parse_args(argv=None) -> argparse.Namespace:
    argv = sys.argv[1:] if argv is None else list(argv)
    command = next((a for a in argv if not a.startswith("-")), None)
    return _parser(command).parse_args(argv)


def guarded(name: str, out, resume: str, action, bad_input: tuple = ()) -> int:
    """Run ``action()`` for the subcommand ``name`` and turn its failures into messages and exit
    codes: 2 bad input (a scene, a run folder, a platform), 3 a blow-up (the last good checkpoint
    kept in ``out``), 130 Ctrl-C (``resume`` is the command that continues)."""
    from .reporters import SimulationBlowup
    from .run import RunFolderError
    from .scene import SceneError
    try:
        action()
    except (SceneError, RunFolderError, *bad_input) as exc:
        print(f"{name}: {exc}", file=sys.stderr)
        return 2
    except SimulationBlowup as exc:
        print(f"{name}: {exc}\nThe last good checkpoint is kept in {out}.", file=sys.stderr)
        return 3
    except RuntimeError as exc:  # e.g. a platform that is not there
        print(f"{name}: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"\n{name}: interrupted; continue with: {resume}", file=sys.stderr)
        return 130
    return 0


def _run(args) -> int:
    from .run import Run
    from .scene import load_scene
    if args.scene is None and not args.resume:
        print("omm-coreshell run: a SCENE is required unless --resume is given", file=sys.stderr)
        return 2

    def action():
        scene = load_scene(args.scene) if args.scene else None
        out = Run(scene, args.out, resume=args.resume, overwrite=args.overwrite, steps=args.steps,
                  platform=args.platform, progress=not args.quiet).run()
        print(f"finished: {out}")

    return guarded("omm-coreshell run", args.out, f"omm-coreshell run --out {args.out} --resume", action)


#: subcommand -> (the module whose ``add_arguments(parser)`` and ``main(args)`` serve it, help,
#: description); "run" is this module's.
_SUBCOMMANDS = {
    "sweep": ("sweep", "run every point of a sweep file on Dask (resumable)",
              "Run the points of SWEEP (a base scene and axes) into one run folder each under --out, on a "
              "local Dask cluster or an existing one; a second call skips finished points and resumes the "
              "others. See docs/sweeps.md."),
    "collect": ("collect", "tabulate a sweep folder into summary.parquet and summary.csv",
                "One row per point and analysed frame: the point's parameters, L/L0, modes, n_sagging, "
                "energies and the wall force."),
    "modemap": ("modemap", "draw the mode map of a sweep folder (PNG and SVG)",
                "Mode bands against two columns of the summary, coexisting modes split."),
    "release": ("release", "remove the compressing wall at a chosen L/L0 and follow the shell (recoil, relaxation)",
                "Release the compression run in SOURCE (a run folder) at --at L/L0 from its nearest saved "
                "state, or run SOURCE (a scene file with a [release] table) and release it; follow it for "
                "--time tau into --out, then fit the relaxation and draw release.png. See docs/release.md."),
    "analyze": ("analyze", "read a run folder's modes, transitions and response; draw it",
                "Classify the modes of every trajectory frame (smooth, groove, spiral, ladder, diamond, "
                "wrinkle, sagging), find transitions in E_tot, F and E_b/E_s, and write modes.csv, "
                "transitions.csv, response.png and pictures/ into DIR. See docs/analysis.md."),
    "movie": ("movie", "render a run folder's compression as a GIF (or MP4 where ffmpeg exists)",
              "One frame per trajectory frame: the shell in 3D, its unrolled map and the force curve."),
}


def main(args: argparse.Namespace) -> int:
    if args.command == "run":
        return _run(args)
    import importlib
    return importlib.import_module(f".{_SUBCOMMANDS[args.command][0]}", __package__).main(args)


def entry_point() -> None:
    sys.exit(main(parse_args()))


if __name__ == "__main__":
    entry_point()
