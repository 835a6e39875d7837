"""``omm-coreshell scenes`` and ``omm-coreshell scenes copy NAME [DEST]``."""

from __future__ import annotations

import sys


def add_arguments(p) -> None:
    """The ``omm-coreshell scenes`` arguments.

    Parameters
    ----------
    p : argparse.ArgumentParser
        The subcommand's parser; the arguments are added to it.
    """
    p.add_argument(
        "action",
        nargs="?",
        choices=("list", "copy"),
        default="list",
        help="list: one line per shipped scene (the default); copy: write NAME out for editing",
    )
    p.add_argument("name", nargs="?", metavar="NAME", help="with copy: the shipped scene (e.g. demo)")
    p.add_argument(
        "dest",
        nargs="?",
        default=".",
        metavar="DEST",
        help="with copy: the folder (default the current one) or the file to write",
    )
    p.add_argument("--overwrite", action="store_true", help="with copy: replace a file that is there")


def main(args) -> int:
    """``omm-coreshell scenes [list | copy NAME [DEST]]``.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed arguments (:func:`add_arguments`).

    Returns
    -------
    int
        The exit status: 0 on success; 2 when copy has no NAME or an unknown one, or its file is there
        without --overwrite, or the package was installed without its scenes.
    """
    from ..model.scene import load_scene
    from ..model.shipped import copy_scene, scene_summary, shipped_scenes, shipped_sweeps

    try:
        if args.action == "copy":
            if args.name is None:
                print("omm-coreshell scenes copy: NAME is required", file=sys.stderr)
                return 2
            target = copy_scene(args.name, args.dest, overwrite=args.overwrite)
            print(f"wrote {target}; run it with: omm-coreshell run {target} --out runs/{target.stem}")
            return 0
        if args.name is not None:
            print("omm-coreshell scenes: NAME is for 'copy' only", file=sys.stderr)
            return 2
        shipped = shipped_scenes()
    except (FileNotFoundError, FileExistsError) as exc:
        print(f"omm-coreshell scenes: {exc}", file=sys.stderr)
        return 2
    from ..sweep.spec import load_sweep

    sweeps = shipped_sweeps()
    width = max(map(len, [*shipped, *sweeps]))
    for name, path in shipped.items():
        beads = load_scene(path).shell.n_beads
        print(f"{name:<{width}}  {beads:>7,} beads  {scene_summary(path)}")
    print(
        f"\n(in {path.parent}) run one: omm-coreshell run NAME --out DIR; "
        "edit one: omm-coreshell scenes copy NAME"
    )
    if sweeps:
        print("\nsweeps:")
        for name, path in sweeps.items():
            sweep = load_sweep(path)
            print(f"{name:<{width}}  {len(sweep.points):>7} points  {scene_summary(path)}")
        print("run one: omm-coreshell sweep NAME --out DIR")
    return 0
