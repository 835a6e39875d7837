"""Platforms and dynamics: units, the platform by name, the integrator, a Context.

Units: sigma = 1 nm, epsilon = 1 kJ/mol, m = 1 amu, so tau = 1 ps exactly and
a reduced temperature T* is T*/KB kelvin.
"""

from __future__ import annotations

import openmm

from ..model.scene import Scene, replace

__all__ = [
    "KB",
    "kelvin",
    "available_platforms",
    "get_platform",
    "on_platform",
    "make_integrator",
    "make_context",
]

#: Boltzmann's constant in kJ/(mol K): a reduced temperature T* is T*/KB kelvin.
KB = 0.00831446261815324


def kelvin(reduced_temperature: float) -> float:
    return reduced_temperature / KB


def available_platforms() -> list[str]:
    return [openmm.Platform.getPlatform(i).getName() for i in range(openmm.Platform.getNumPlatforms())]


def get_platform(name: str, precision: str | None = None, threads: int | None = None):
    """The OpenMM platform called ``name`` and its properties.

    Raises RuntimeError naming the platforms that are there if ``name`` is not."""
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
    """``scene`` to run on ``platform`` (its precision and threads reset to the platform's defaults);
    ``scene`` itself when ``platform`` is None or already the scene's."""
    if platform is None or platform == scene.run.platform:
        return scene
    return replace(scene, **{"run.platform": platform, "run.precision": None, "run.threads": None})


def make_integrator(scene: Scene) -> openmm.Integrator:
    """LangevinMiddleIntegrator at the scene's temperature, friction and time step."""
    d = scene.dynamics
    integrator = openmm.LangevinMiddleIntegrator(kelvin(d.temperature), d.friction, d.dt)
    integrator.setRandomNumberSeed(d.seed)
    return integrator


def make_context(
    built, platform: str | None = None, precision: str | None = None, threads: int | None = None
) -> openmm.Context:
    """A Context for a BuiltSystem at its built positions (velocities at the scene's temperature)."""
    run = built.scene.run
    plat, props = get_platform(
        platform or run.platform,
        precision if platform else run.precision,
        threads if platform else run.threads,
    )
    context = openmm.Context(built.system, make_integrator(built.scene), plat, props)
    context.setPositions(built.positions)
    d = built.scene.dynamics
    if d.temperature > 0:
        context.setVelocitiesToTemperature(kelvin(d.temperature), d.seed)
    return context
