"""What a run of a scene will cost here, before it runs (``omm-coreshell info SCENE``).

:func:`estimate` builds the scene's System and a Context on its platform, as the runner does, and
times a few steps there: the counts (beads, bonds, angles, steps to run), the memory the System and
the Context take (measured: the growth of this process's resident set while they are built, so an
estimate from below where freed memory is reused), and the wall time the run will take here, from
the rate of ``timed`` steps after ``warmup`` steps (the moving wall advanced in its chunks, as in a
run) plus the time of one report row (the energy of each force group and the walls' forces) for each
row the run writes.  It writes nothing.

A quasistatic scene (walls.protocol) costs relaxations, not steps: the estimate also runs its first
``QUASISTATIC_TIMED`` increments from rest, and counts the increments to walls.target at the largest
increment, each at the measured mean (force evaluations and seconds).  It is a floor: near an
instability the increments shrink and snaps are refined with more tries; whole runs past their first
buckling cost 7 to 15 times as much per unit of L/L0 (``QUASISTATIC_BUCKLED``, measured), the range
it prints beside the floor.  An adaptive scene takes at
least the steady run's steps (more while the wall holds or goes slow).

The rate is this machine's at this moment: on a machine shared with other work it moves with the
load (``load_average`` says what it was).
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass

from ..model.forces import build_system
from ..model.scene import Scene
from .drivers import WallReporter
from .platform import get_platform, kelvin, make_integrator, on_platform
from .sampling import BlowupBounds, sample

__all__ = [
    "Estimate",
    "estimate",
    "resident_bytes",
    "ResourceError",
    "UnstableSceneError",
    "BYTES_PER_BEAD",
    "MAX_STEPS",
    "memory_needed",
    "available_memory",
    "check_resources",
    "QUASISTATIC_TIMED",
]

#: Increments a quasistatic estimate runs.
QUASISTATIC_TIMED = 2

#: What whole quasistatic runs past their first buckling cost per unit of L/L0, over what the
#: estimate's first increments (the elastic branch) give: measured 2026-12-18 with ``omm-coreshell
#: info`` on each run's scene against its report.csv (docs/protocols.md, "What the estimate says"):
#: the small thick shell to 0.88, 7.1; the half-size thick shell to 0.919, 15.2; the thin response
#: shell to 0.80, 15.0; the full-size thick shell to 0.759, 14.4.
QUASISTATIC_BUCKLED = (7.0, 15.0)

#: Peak memory of a run per bead, in bytes, and the fixed part (the interpreter, OpenMM, the plugin),
#: with a margin of about 1.4: the peak resident set of a 20-step ``Run`` on CPU was 127 MB at 744
#: beads, 157 MB at 7,308, 281 MB at 29,232 (279 MB on Reference), 447 MB at 58,232 and 976 MB at
#: 162,976, i.e. about 120 MB + 5.3 to 5.7 kB per bead (docs/reliability.md).
BYTES_PER_BEAD = 8_000
BASE_BYTES = 200 * 2**20
#: More steps than this are refused unless ``allow_huge``: at 1e4 steps/s, 3 years.
MAX_STEPS = 10**12


class UnstableSceneError(ValueError):
    """The scene's dynamics blows up before it can be timed (the cause named where it is known)."""


class ResourceError(ValueError):
    """A run that would not fit this machine, or a step count that cannot be meant."""


def memory_needed(scene: Scene) -> int:
    """The peak memory a run of ``scene`` takes, from its bead count, in bytes (without building it).

    ``BASE_BYTES + BYTES_PER_BEAD * n_beads``, measured on the CPU platform (the largest of the
    platforms' host memory; a GPU run needs about as much on the device besides).

    Parameters
    ----------
    scene : Scene
        The scene.

    Returns
    -------
    int
        Bytes.
    """
    return int(BASE_BYTES + BYTES_PER_BEAD * scene.shell.n_beads)


def available_memory() -> int | None:
    """The memory this machine can give a new process now (Linux: MemAvailable), in bytes, or None.

    Returns
    -------
    int or None
        Bytes; None where /proc/meminfo has no MemAvailable.
    """
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


def check_resources(scene: Scene, steps: int | None, allow_huge: bool = False) -> None:
    """Refuse a run that cannot be meant or would not fit here, before anything is allocated.

    Refused always: a moving wall driven to or past L = 0 within ``steps``.  Refused unless
    ``allow_huge``: more than :data:`MAX_STEPS` steps, and a run whose :func:`memory_needed` exceeds
    the memory available here (:func:`available_memory`).

    Parameters
    ----------
    scene : Scene
        The scene.
    steps : int or None
        The steps the run will take (None: check the memory only).
    allow_huge : bool, default False
        Skip the step-count and memory limits (``--allow-huge``).

    Raises
    ------
    ResourceError
        Naming the numbers and the override.
    """
    w = scene.walls
    if steps is not None and w is not None and w.v < 0:
        L_end = scene.shell.length + w.v * scene.dynamics.dt * steps
        if L_end <= 0:
            raise ResourceError(
                f"{steps:,} steps drive the wall to L = {L_end:.4g} sigma, past L = 0 (L0 = "
                f"{scene.shell.length:.4g}, v = {w.v:g}, dt = {scene.dynamics.dt:g}); ask for fewer "
                f"steps (at most {int(scene.shell.length / (-w.v * scene.dynamics.dt)):,})"
            )
    if allow_huge:
        return
    if steps is not None and steps > MAX_STEPS:
        raise ResourceError(
            f"{steps:,} steps is more than {MAX_STEPS:.0e} (years of computing); if it is meant, "
            "pass --allow-huge (Python: allow_huge=True)"
        )
    need, have = memory_needed(scene), available_memory()
    if have is not None and need > have:
        raise ResourceError(
            f"the shell has {scene.shell.n_beads:,} beads; a run needs about {need / 2**30:.3g} GiB "
            f"({BYTES_PER_BEAD:,} bytes per bead + {BASE_BYTES / 2**20:.0f} MiB) and this machine has "
            f"{have / 2**30:.3g} GiB available; make the shell smaller (shell.R0, shell.L0, shell.a0), "
            "or pass --allow-huge (Python: allow_huge=True) to try anyway"
        )


@dataclass
class Estimate:
    """The cost of a run (:func:`estimate`).

    Parameters
    ----------
    n_beads, n_bonds, n_angles : int
        The counts of the System.
    steps : int
        The steps to run.
    platform : str
        The OpenMM platform timed.
    forces : str
        "compiled" (the plugin's shell force) or "custom" (OpenMM's Custom forces).
    memory_bytes : int or None
        System + Context, measured, in bytes (``memory_method`` says how; None where it cannot be
        measured).
    memory_method : str
        How ``memory_bytes`` was measured.
    build_seconds : float
        Building the System and the Context, in seconds.
    rate : float
        Steps/s of the timed steps.
    report_seconds : float
        One report row, in seconds.
    n_reports : int
        Rows the run writes.
    seconds : float
        The run's estimated wall time here (build + steps / rate + rows), in seconds.
    timed, warmup : int
        The steps timed and run before.
    load_average : float or None
        The 1-minute load average while timing (None where the OS has none).
    protocol : str, default "steady"
        walls.protocol ("steady" without walls).
    increments : int, default 0
        Quasistatic: the increments to walls.target at the largest increment.
    increment_evaluations : float, default 0
        Quasistatic: force evaluations per increment, the mean of the timed ones.
    increment_seconds : float, default 0
        Quasistatic: seconds per increment, the mean of the timed ones.
    """

    n_beads: int
    n_bonds: int
    n_angles: int
    steps: int
    platform: str
    forces: str
    memory_bytes: int | None
    memory_method: str
    build_seconds: float
    rate: float
    report_seconds: float
    n_reports: int
    seconds: float
    timed: int
    warmup: int
    load_average: float | None
    protocol: str = "steady"
    increments: int = 0
    increment_evaluations: float = 0.0
    increment_seconds: float = 0.0

    @property
    def buckled_seconds(self) -> tuple[float, float]:
        """Quasistatic: the wall time if the shell buckles on the way, as the measured runs did
        (QUASISTATIC_BUCKLED times the increments' share of ``seconds``, plus the build), seconds."""
        rest = self.seconds - self.build_seconds
        return tuple(self.build_seconds + f * rest for f in QUASISTATIC_BUCKLED)

    def summary(self) -> str:
        """The estimate as lines of text (what ``omm-coreshell info`` prints).

        Returns
        -------
        str
            Six lines: counts, steps, platform, memory, speed, wall time.
        """
        mem = (
            "unknown (no /proc/self/statm here)"
            if self.memory_bytes is None
            else f"{self.memory_bytes / 2**20:.1f} MiB ({self.memory_method})"
        )
        load = "" if self.load_average is None else f"; load average {self.load_average:.2f}"
        if self.protocol == "quasistatic":
            return "\n".join(
                [
                    f"beads: {self.n_beads:,}   bonds: {self.n_bonds:,}   angles: {self.n_angles:,}",
                    f"protocol: quasistatic, at least {self.increments:,} increments (the largest increment)",
                    f"platform: {self.platform} ({self.forces} forces)",
                    f"memory, System + Context: {mem}",
                    f"one increment here: {self.increment_evaluations:,.0f} force evaluations, "
                    f"{self.increment_seconds:.2f} s (the first {QUASISTATIC_TIMED} from rest{load})",
                    f"wall time here: at least {format_seconds(self.seconds)} "
                    f"({self.increments:,} increments x {self.increment_seconds:.2f} s, "
                    f"{self.build_seconds:.1f} s to build); near an instability the increments shrink and "
                    "snaps are refined",
                    f"if the shell buckles on the way: {format_seconds(self.buckled_seconds[0])} to "
                    f"{format_seconds(self.buckled_seconds[1])} (runs past their first buckling took "
                    f"{QUASISTATIC_BUCKLED[0]:g} to {QUASISTATIC_BUCKLED[1]:g} times the first increments' "
                    "cost per unit of L/L0)",
                ]
            )
        at_least = "at least " if self.protocol == "adaptive" else ""
        return "\n".join(
            [
                f"beads: {self.n_beads:,}   bonds: {self.n_bonds:,}   angles: {self.n_angles:,}",
                f"steps to run: {at_least}{self.steps:,}"
                + (" (adaptive: more while the wall holds or goes slow)" if at_least else ""),
                f"platform: {self.platform} ({self.forces} forces)",
                f"memory, System + Context: {mem}",
                f"speed here: {self.rate:,.0f} steps/s ({self.timed} steps timed after {self.warmup} of "
                f"warm-up{load}); one report row {1e3 * self.report_seconds:.1f} ms",
                f"wall time here: {at_least or 'about '}{format_seconds(self.seconds)} "
                f"({self.steps:,} steps, "
                f"{self.n_reports:,} report rows, {self.build_seconds:.1f} s to build)",
            ]
        )


def format_seconds(seconds: float) -> str:
    """``seconds`` as "3 h 25 min", "12 min 5 s" or "42 s".

    Parameters
    ----------
    seconds : float
        A duration, in seconds.

    Returns
    -------
    str
        Days and hours from a day, hours and minutes from an hour, minutes and seconds from a minute,
        else seconds (one decimal below 10 s).
    """
    s = int(round(seconds))
    if s >= 86400:
        return f"{s // 86400} d {s % 86400 // 3600} h"
    if s >= 3600:
        return f"{s // 3600} h {s % 3600 // 60} min"
    if s >= 60:
        return f"{s // 60} min {s % 60} s"
    return f"{seconds:.1f} s" if seconds < 10 else f"{s} s"


def resident_bytes() -> int | None:
    """This process's resident set size in bytes (Linux: /proc/self/statm), or None.

    Returns
    -------
    int or None
        The resident set size in bytes; None where /proc/self/statm cannot be read.
    """
    try:
        with open("/proc/self/statm") as fh:
            return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, IndexError):
        return None


def estimate(
    scene: Scene,
    steps: int | None = None,
    platform: str | None = None,
    timed: int = 200,
    warmup: int = 50,
    allow_huge: bool = False,
) -> Estimate:
    """Estimate the run of ``scene`` here (see the module docstring).

    Parameters
    ----------
    scene : Scene
        The scene.
    steps : int, optional
        The steps to run (default: the scene's, until walls.target or run.steps).
    platform : str, optional
        Overrides run.platform.
    timed : int, default 200
        Steps timed, after ``warmup`` steps.
    warmup : int, default 50
        Steps run before timing.
    allow_huge : bool, default False
        Build even a shell larger than this machine's available memory (:func:`check_resources`).

    Returns
    -------
    Estimate
        The counts, memory, rate and estimated wall time; nothing is written.

    Raises
    ------
    ValueError
        If ``steps`` or ``timed`` is not positive, or ``warmup`` is negative.
    ResourceError
        Without ``allow_huge``, if the shell would not fit in the memory available here.
    UnstableSceneError
        If the timing steps blow up: the scene's own cause named where it has one (a time step
        beyond the lattice's stability limit, a thermostat above T_max, a wall too fast for its
        contact; :meth:`~omm_coreshell.run.sampling.BlowupBounds.scene_causes`).
    """
    import openmm

    if steps is not None and steps <= 0:
        raise ValueError(f"steps must be a positive number of steps, got {steps}")
    if timed <= 0 or warmup < 0:
        raise ValueError(f"timed must be positive and warmup not negative, got {timed} and {warmup}")
    scene = on_platform(scene, platform)
    check_resources(scene, None, allow_huge)
    r, d = scene.run, scene.dynamics
    n_steps = scene.n_steps if steps is None else int(steps)
    rss0 = resident_bytes()
    t0 = time.perf_counter()
    built = build_system(scene)
    plat, props = get_platform(r.platform, r.precision, r.threads)
    context = openmm.Context(built.system, make_integrator(scene), plat, props)
    context.setPositions(built.positions)
    if d.temperature > 0:
        context.setVelocitiesToTemperature(kelvin(d.temperature), d.seed)
    context.getState(energy=True)  # the first force evaluation (kernels compiled, lists built)
    build_seconds = time.perf_counter() - t0
    rss1 = resident_bytes()
    integrator = context.getIntegrator()
    wall = WallReporter.for_scene(built) if "wall_moving" in built.groups and scene.walls.v != 0 else None
    chunk = wall.interval if wall is not None else timed

    def advance(n: int) -> None:
        done = 0
        while done < n:
            k = min(chunk, n - done)
            if wall is not None:
                wall.apply(context, integrator.getStepSize(), context.getState().getTime())
            integrator.step(k)
            done += k

    try:
        advance(warmup)
        context.getState(positions=True)  # wait for the device
        t1 = time.perf_counter()
        advance(timed)
        context.getState(positions=True)
    except openmm.OpenMMException as exc:  # NaN coordinates: the dynamics cannot be timed
        causes = BlowupBounds.for_built(built).scene_causes(built)
        why = "; ".join(why for _, why in causes) or f"OpenMM: {str(exc).split('.')[0]}"
        raise UnstableSceneError(
            f"the scene's dynamics blows up within {warmup + timed} steps: {why}"
        ) from None
    step_seconds = (time.perf_counter() - t1) / timed
    t2 = time.perf_counter()
    state = context.getState(positions=True, energy=True)
    sample(context, built, state, context.getStepCount())
    report_seconds = time.perf_counter() - t2
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
    n_reports = n_steps // r.report_interval
    seconds = build_seconds + n_steps * step_seconds + n_reports * report_seconds
    protocol = "steady" if scene.walls is None else scene.walls.mode
    quasi = {}
    if protocol == "quasistatic":
        quasi = _quasistatic_cost(context, built)
        seconds = build_seconds + quasi["increments"] * quasi["increment_seconds"]
    return Estimate(
        n_beads=built.lattice.n_beads,
        n_bonds=len(built.lattice.bonds),
        n_angles=len(built.lattice.angles),
        steps=n_steps,
        platform=r.platform,
        forces="compiled" if getattr(built, "compiled", False) else "custom",
        memory_bytes=None if rss0 is None or rss1 is None else max(rss1 - rss0, 0),
        memory_method="measured: growth of the resident set while building them",
        build_seconds=build_seconds,
        rate=1.0 / step_seconds if step_seconds > 0 else math.inf,
        report_seconds=report_seconds,
        n_reports=n_reports,
        seconds=seconds,
        timed=timed,
        warmup=warmup,
        load_average=load,
        protocol=protocol,
        **quasi,
    )


def _quasistatic_cost(context, built) -> dict:
    """Run QUASISTATIC_TIMED increments of a quasistatic scene from rest; their mean cost and the
    increments to walls.target at the largest increment."""
    from .precondition import shell_preconditioner
    from .quasistatic import Quasistatic

    w = built.scene.walls
    context.setPositions(built.positions)
    context.setVelocities(0 * built.positions)
    context.setParameter("wall_moving_z", built.wall_z0[1])
    q = Quasistatic.for_scene(built, context, precondition=shell_preconditioner(built, context))
    q.start()
    t0 = time.perf_counter()
    spent = sum(q.advance().evaluations for _ in range(QUASISTATIC_TIMED))
    return {
        "increments": math.ceil(abs(w.target - 1.0) / w.quasistatic["increment"]),
        "increment_evaluations": spent / QUASISTATIC_TIMED,
        "increment_seconds": (time.perf_counter() - t0) / QUASISTATIC_TIMED,
    }
