"""The command line: ``omm-coreshell COMMAND ...``, one module of this package per subcommand.

Each subcommand module has ``add_arguments(parser)`` and ``main(args) -> exit status``; only the
module of the subcommand being run is imported, so that ``--help`` and ``run`` do not pay for
pandas, matplotlib and scipy.  ``entry_point()`` is what ``[project.scripts]`` registers.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys

__all__ = ["SUBCOMMANDS", "parse_args", "configure_logging", "main", "run_cli", "entry_point"]

#: subcommand -> (its module in omm_coreshell.cli, help, description)
SUBCOMMANDS = {
    "run": (
        "run",
        "run a scene into a run folder",
        "Build the shell of SCENE and compress it (Langevin dynamics), writing report.csv, trajectory.dcd, "
        "topology.pdb, system.xml, scene.toml, checkpoint.chk and status.json into --out.",
    ),
    "scenes": (
        "scenes",
        "list the scenes shipped with the package, or copy one out for editing",
        "List the shipped scenes (one line each: name, beads, description); 'scenes copy NAME [DEST]' "
        "writes one out. 'omm-coreshell run NAME --out DIR' runs one by name from any folder.",
    ),
    "info": (
        "info",
        "what a run of a scene will cost here: counts, memory, steps/s, wall time",
        "Build the System and a Context of SCENE on its platform, time a few steps there and print the "
        "bead, bond and angle counts, the steps to run, the memory of the System and the Context "
        "(measured), the rate in steps/s and the wall time the run will take on this machine.",
    ),
    "sweep": (
        "sweep",
        "run every point of a sweep file on Dask (resumable)",
        "Run the points of SWEEP (a base scene and axes) into one run folder each under --out, on a "
        "local Dask cluster or an existing one; a second call skips finished points and resumes the "
        "others. See docs/sweeps.md.",
    ),
    "collect": (
        "collect",
        "tabulate a sweep folder into summary.parquet and summary.csv",
        "One row per point and analyzed frame: the point's parameters, L/L0, modes, n_sagging, "
        "energies and the wall force.",
    ),
    "modemap": (
        "modemap",
        "draw the mode map of a sweep folder (PNG and SVG)",
        "Mode bands against two columns of the summary, coexisting modes split.",
    ),
    "release": (
        "release",
        "remove the compressing wall at a chosen L/L0 and follow the shell (recoil, relaxation)",
        "Release the compression run in SOURCE (a run folder) at --at L/L0 from its nearest saved "
        "state, or run SOURCE (a scene file with a [release] table) and release it; follow it for "
        "--time tau into --out, then fit the relaxation and draw release.png. See docs/release.md.",
    ),
    "analyze": (
        "analyze",
        "read a run folder's modes, transitions and response; draw it",
        "Classify the modes of every trajectory frame, find transitions in E_tot, F and E_b/E_s, and "
        "write modes.csv, transitions.csv, response.png and pictures/ into DIR. See docs/analysis.md.",
    ),
    "reproduce": (
        "reproduce",
        "run one of the study's experiments at a size and draw its figure",
        "Run EXPERIMENT (or 'all', or 'list') at --size tiny, scaled or full: its points as one "
        "sweep, then its figure and tables. See docs/results.md.",
    ),
    "movie": (
        "movie",
        "render a run folder's compression as a GIF (or MP4 where ffmpeg exists)",
        "One frame per trajectory frame: the shell in 3D, its unrolled map and the force curve.",
    ),
    "export": (
        "export",
        "write a run folder's shell for OVITO or ParaView (extended XYZ, VTK or GSD)",
        "The shell of every --every-th trajectory frame with per-bead fields: r - R0, the energy of "
        "each term, the mode of the bead's region, ring and column indices. Into --out (default "
        "RUN/export). See docs/analysis.md.",
    ),
}


def _parser(command: str | None = None) -> argparse.ArgumentParser:
    """The parser; ``command`` is the subcommand whose own options are added (its module imported)."""
    from .. import __version__

    p = argparse.ArgumentParser(
        prog="omm-coreshell",
        description="Simulate a thin cylindrical shell compressed over a rigid core, in OpenMM. "
        "All quantities are in reduced Lennard-Jones units (sigma, epsilon, m, tau).",
    )
    p.add_argument("--version", action="version", version=f"omm-coreshell {__version__}")
    p.add_argument(
        "--debug",
        action="store_true",
        help="show the Python traceback of a failure (by default an expected failure is one line "
        "and exit status 2, an unexpected one exits with 70 and names its error)",
    )
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, (module, help_, description) in SUBCOMMANDS.items():
        sp = sub.add_parser(name, help=help_, description=description)
        if name == command:
            importlib.import_module(f".{module}", __package__).add_arguments(sp)
            _add_output_options(sp)
    return p


def _add_output_options(sp) -> None:
    """-v/--verbose and -q/--quiet, on every subcommand."""
    g = sp.add_argument_group("output")
    g.add_argument("-v", "--verbose", action="store_true", help="debug messages too, mdtraj's among them")
    g.add_argument("-q", "--quiet", action="store_true", help="no progress bar; only warnings and errors")


class _Formatter(logging.Formatter):
    """INFO as the message alone; other levels behind their name ("warning: ...")."""

    def format(self, record: logging.LogRecord) -> str:
        text = super().format(record)
        return text if record.levelno == logging.INFO else f"{record.levelname.lower()}: {text}"


def configure_logging(verbose: bool = False, quiet: bool = False) -> None:
    """Show the package's log messages (the ``omm_coreshell`` logger) on stderr, as the command line does.

    INFO and above by default, DEBUG and above with ``verbose`` (mdtraj's DCD chatter among them,
    :mod:`omm_coreshell.run.quiet`), WARNING and above with ``quiet``.  Calling it again replaces the
    handler it added before.  Scripts may call it too, or configure :mod:`logging` themselves.

    Parameters
    ----------
    verbose : bool, default False
        Debug messages too.
    quiet : bool, default False
        Only warnings and errors (``verbose`` wins where both are given).
    """
    logger = logging.getLogger("omm_coreshell")
    for h in [h for h in logger.handlers if getattr(h, "omm_coreshell_cli", False)]:
        logger.removeHandler(h)
    handler = logging.StreamHandler(sys.stderr)
    handler.omm_coreshell_cli = True
    handler.setFormatter(_Formatter("%(message)s"))
    logger.addHandler(handler)
    logger.setLevel(logging.DEBUG if verbose else logging.WARNING if quiet else logging.INFO)


def parse_args(argv=None) -> argparse.Namespace:
    """Parse the command line (``sys.argv[1:]`` by default).

    Only the subcommand named (the first argument not starting with "-") gets its own options.

    Parameters
    ----------
    argv : sequence of str, optional
        The arguments; default ``sys.argv[1:]``.

    Returns
    -------
    argparse.Namespace
        The parsed arguments; ``command`` is the subcommand.
    """
    argv = sys.argv[1:] if argv is None else list(argv)
    command = next((a for a in argv if not a.startswith("-")), None)
    return _parser(command).parse_args(argv)


def main(args: argparse.Namespace) -> int:
    """Run the parsed subcommand; return its exit status.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed arguments (:func:`parse_args`).

    Returns
    -------
    int
        The subcommand's exit status.
    """
    configure_logging(getattr(args, "verbose", False), getattr(args, "quiet", False))
    return importlib.import_module(f".{SUBCOMMANDS[args.command][0]}", __package__).main(args)


def run_cli(argv=None, *, after_signals=None) -> int:
    """Parse ``argv`` and run the subcommand, turning every failure into a message and an exit status.

    An expected failure (a bad scene, file, run folder or option: :func:`~.errors.expected`) is one
    line on stderr naming the file or key, exit status 2; a stop by SIGINT, SIGTERM or SIGHUP exits
    with 128 + the signal (130, 143, 129); anything else is a bug: one line naming the error and
    exit status 70 (sysexits.h's EX_SOFTWARE).  With ``--debug`` the traceback is printed too.

    Parameters
    ----------
    argv : sequence of str, optional
        The arguments; default ``sys.argv[1:]``.
    after_signals : optional
        The handler SIGINT, SIGTERM and SIGHUP get once the subcommand is over (the console script:
        ``signal.SIG_IGN``, so that a late signal cannot cut its report short); default: the ones
        before.

    Returns
    -------
    int
        The exit status (docs/reliability.md lists them).
    """
    import traceback

    from ..run.signals import exit_status, signals_as_interrupts
    from .errors import EX_SOFTWARE, describe, expected

    try:
        args = parse_args(argv)
    except SystemExit as exc:  # argparse: --help, --version, or a bad option (status 2)
        return exc.code if isinstance(exc.code, int) else 2
    name = f"omm-coreshell {args.command}"
    try:
        with signals_as_interrupts(after=after_signals):
            return main(args)
    except KeyboardInterrupt as exc:
        if args.debug:
            traceback.print_exc()
        print(f"\n{name}: {exc or 'stopped by SIGINT'}", file=sys.stderr)
        return exit_status(exc)
    except Exception as exc:  # noqa: BLE001 - the one place every failure is turned into a status
        if args.debug:
            traceback.print_exc()
        if expected(exc):
            print(f"{name}: {describe(exc)}", file=sys.stderr)
            return 2
        print(
            f"{name}: internal error: {type(exc).__name__}: {exc}\n(this is a bug: rerun with "
            "omm-coreshell --debug ... for the traceback, and please report it)",
            file=sys.stderr,
        )
        return EX_SOFTWARE


def entry_point() -> None:
    """The ``omm-coreshell`` console script."""
    import signal

    sys.exit(run_cli(after_signals=signal.SIG_IGN))


if __name__ == "__main__":
    entry_point()
