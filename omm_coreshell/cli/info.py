"""``omm-coreshell info SCENE``: what a run of SCENE will cost here (run/estimate.py)."""

from __future__ import annotations

from .errors import guarded
from .options import at_most, count


def add_arguments(p) -> None:
    """The ``omm-coreshell info`` arguments.

    Parameters
    ----------
    p : argparse.ArgumentParser
        The subcommand's parser; the arguments are added to it.
    """
    p.add_argument("scene", help="scene file (TOML), or the name of a shipped scene (omm-coreshell scenes)")
    p.add_argument("--steps", type=count, help="steps the run would take (default: until walls.target)")
    p.add_argument("--platform", help="OpenMM platform to time (default: the scene's run.platform)")
    p.add_argument(
        "--timed-steps", type=at_most(10**9), default=200, help="steps timed for the rate (default 200)"
    )
    p.add_argument(
        "--warmup", type=at_most(10**9, 0), default=50, help="steps run before timing (default 50)"
    )
    p.add_argument(
        "--allow-huge", action="store_true", help="build even a shell larger than the memory available here"
    )


def main(args) -> int:
    """``omm-coreshell info SCENE``: print what a run of SCENE will cost here (it writes nothing).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed arguments (:func:`add_arguments`).

    Returns
    -------
    int
        The exit status: 0 on success, 2 on bad input (an invalid scene, bad step counts, a missing
        platform) (:func:`~omm_coreshell.cli.errors.guarded`).
    """
    from ..model.scene import load_scene
    from ..run.estimate import available_memory, estimate, memory_needed

    def action():
        scene = load_scene(args.scene)
        est = estimate(
            scene,
            steps=args.steps,
            platform=args.platform,
            timed=args.timed_steps,
            warmup=args.warmup,
            allow_huge=args.allow_huge,
        )
        print(f"scene: {args.scene}")
        print(est.summary())
        have = available_memory()
        print(
            f"memory of a run, from the bead count: about {memory_needed(scene) / 2**20:,.0f} MiB"
            + ("" if have is None else f" (available here: {have / 2**20:,.0f} MiB)")
        )

    return guarded("omm-coreshell info", None, "", action, bad_input=(ValueError,))
