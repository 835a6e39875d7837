"""Platforms and dynamics: units, the platform by name, the integrator, a Context.

Units: sigma = 1 nm, epsilon = 1 kJ/mol, m = 1 amu, so tau = 1 ps exactly and
a reduced temperature T* is T*/KB kelvin.
"""

from __future__ import annotations

import openmm

from ..model import plugin
from ..model.forces import platform_mismatch, uses_plugin
from ..model.scene import Scene, replace

__all__ = [
    "KB",
    "kelvin",
    "available_platforms",
    "get_platform",
    "on_platform",
    "make_integrator",
    "make_context",
    "set_initial_state",
]

#: Boltzmann's constant in kJ/(mol K): a reduced temperature T* is T*/KB kelvin.
KB = 0.00831446261815324


def kelvin(reduced_temperature: float) -> float:
    """The OpenMM temperature of a reduced temperature T*: T*/KB.

    Parameters
    ----------
    reduced_temperature : float
        T*, in epsilon/k_B.

    Returns
    -------
    float
        The temperature in kelvin (with epsilon = 1 kJ/mol).
    """
    return reduced_temperature / KB


def available_platforms() -> list[str]:
    """The names of the OpenMM platforms loaded here.

    Returns
    -------
    list of str
        Platform names ("Reference", "CPU", "CUDA", ...), in OpenMM's order.
    """
    return [openmm.Platform.getPlatform(i).getName() for i in range(openmm.Platform.getNumPlatforms())]


def get_platform(name: str, precision: str | None = None, threads: int | None = None):
    """The OpenMM platform called ``name`` and its properties.

    Parameters
    ----------
    name : str
        The platform's name ("Reference", "CPU", "CUDA", "OpenCL", "HIP").
    precision : str, optional
        "single", "mixed" or "double"; only for CUDA, OpenCL and HIP.  Default: the platform's.
    threads : int, optional
        Threads; only for the CPU platform.  Default: the platform's.

    Returns
    -------
    platform : openmm.Platform
        The platform.
    properties : dict
        Its properties ("Precision", "Threads") for :class:`openmm.Context`.

    Raises
    ------
    RuntimeError
        Naming the platforms that are there (and the plugin load failures) if ``name`` is not; also if
        ``precision`` or ``threads`` do not apply to the platform.
    """
    try:
        platform = openmm.Platform.getPlatformByName(name)
    except Exception:
        failures = "; ".join(openmm.Platform.getPluginLoadFailures()) or "none"
        raise RuntimeError(
            f"the OpenMM platform {name!r} is not available here; available: "
            f"{', '.join(available_platforms())} (plugin load failures: {failures})"
        ) from None
    props = {}
    if precision is not None:
        if name not in ("CUDA", "OpenCL", "HIP"):
            raise RuntimeError(f"the {name} platform has no precision setting")
        props["Precision"] = precision
    if threads is not None:
        if name != "CPU":
            raise RuntimeError("threads apply to the CPU platform only")
        props["Threads"] = str(threads)
    return platform, props


def on_platform(scene: Scene, platform: str | None) -> Scene:
    """``scene`` to run on ``platform`` (its precision and threads reset to the platform's defaults).

    Parameters
    ----------
    scene : Scene
        The scene.
    platform : str or None
        The platform's name, or None to keep the scene's.

    Returns
    -------
    Scene
        A copy with ``run.platform`` set and ``run.precision``, ``run.threads`` None; ``scene`` itself when
        ``platform`` is None or already the scene's.
    """
    if platform is None or platform == scene.run.platform:
        return scene
    return replace(scene, **{"run.platform": platform, "run.precision": None, "run.threads": None})


def make_integrator(scene: Scene) -> openmm.Integrator:
    """The Langevin integrator at the scene's temperature, friction and time step.

    Where the scene's System gets the compiled shell force (:func:`~omm_coreshell.model.forces.uses_plugin`,
    the one choice of the backend, which makes it on Reference and CPU only), the compiled
    ``ShellIntegrator`` of plugin/ (:func:`omm_coreshell.model.plugin.make_integrator`): the scheme of
    OpenMM's LangevinMiddleIntegrator, whose CPU kernel does not gain from a second thread (its random
    numbers share a cache line between threads).  Otherwise OpenMM's LangevinMiddleIntegrator.

    Parameters
    ----------
    scene : Scene
        Its dynamics give the temperature (reduced, converted with :func:`kelvin`), friction (1/tau),
        time step (tau) and random seed; its run.forces and run.platform choose the integrator.

    Returns
    -------
    openmm.Integrator
        ShellIntegrator or LangevinMiddleIntegrator, seeded with ``dynamics.seed``.
    """
    return _integrator(scene, uses_plugin(scene))


def _integrator(scene: Scene, compiled: bool) -> openmm.Integrator:
    d = scene.dynamics
    if compiled:
        return plugin.make_integrator(kelvin(d.temperature), d.friction, d.dt, d.seed)
    integrator = openmm.LangevinMiddleIntegrator(kelvin(d.temperature), d.friction, d.dt)
    integrator.setRandomNumberSeed(d.seed)
    return integrator


def make_context(
    built, platform: str | None = None, precision: str | None = None, threads: int | None = None
) -> openmm.Context:
    """A Context for a BuiltSystem at its built positions (velocities at the scene's temperature).

    The System is used as it is (with any change made to it since it was built), so it must be one
    whose forces are right on ``platform``: a System built for Reference or CPU runs on either, one with
    the Custom forces built for a GPU platform on any platform; a System with the compiled shell force,
    or a CustomAngleForce bending, is refused on a GPU platform
    (:func:`~omm_coreshell.model.forces.platform_mismatch`).  Build it for that platform instead:
    ``build_system(on_platform(scene, "CUDA"))``.  The integrator follows the System: the
    ShellIntegrator where it has the compiled shell force, LangevinMiddleIntegrator otherwise.

    Parameters
    ----------
    built : BuiltSystem
        The system and its scene.
    platform : str, optional
        The platform's name; default the one it was built for (``built.platform``, the scene's
        ``run.platform``), with the scene's precision and threads (``precision`` and ``threads`` are
        then ignored).
    precision : str, optional
        With ``platform``: as for :func:`get_platform`.
    threads : int, optional
        With ``platform``: as for :func:`get_platform`.

    Returns
    -------
    openmm.Context
        The context, positions set; velocities drawn at the scene's temperature (seed
        ``dynamics.seed``) when it is above 0, else left at zero.

    Raises
    ------
    RuntimeError
        If ``platform`` is not available here, or ``built`` was built for a platform whose forces are
        wrong on it (the message names both and what to do).
    """
    run = built.scene.run
    name = platform or built.platform
    problem = platform_mismatch(built, name)
    if problem:
        raise RuntimeError(problem)
    plat, props = get_platform(
        name,
        precision if platform else run.precision,
        threads if platform else run.threads,
    )
    context = openmm.Context(built.system, _integrator(built.scene, built.compiled), plat, props)
    set_initial_state(context, built)
    return context


def set_initial_state(context: openmm.Context, built) -> None:
    """Put ``context`` at the built shell: its positions, and velocities drawn at the scene's
    temperature (seed ``dynamics.seed``) when it is above 0 (else left as they are).

    Parameters
    ----------
    context : openmm.Context
        A Context of ``built.system``.
    built : BuiltSystem
        The system, its positions and its scene.
    """
    context.setPositions(built.positions)
    d = built.scene.dynamics
    if d.temperature > 0:
        context.setVelocitiesToTemperature(kelvin(d.temperature), d.seed)
