"""Dynamics: units, the platform by name, the integrator and the moving wall.

Units: sigma = 1 nm, epsilon = 1 kJ/mol, m = 1 amu, so tau = 1 ps exactly and
a reduced temperature T* is T*/KB kelvin.
"""
from __future__ import annotations

import openmm

from ..model.scene import Scene

__all__ = ["KB", "kelvin", "get_platform", "make_integrator", "WallDriver", "make_context"]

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
        raise RuntimeError(f"the OpenMM platform {name!r} is not available here; available: "
                           f"{', '.join(available_platforms())} (plugin load failures: {failures})") from None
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


def make_integrator(scene: Scene) -> openmm.Integrator:
    """LangevinMiddleIntegrator at the scene's temperature, friction and time step."""
    d = scene.dynamics
    integrator = openmm.LangevinMiddleIntegrator(kelvin(d.temperature), d.friction, d.dt)
    integrator.setRandomNumberSeed(d.seed)
    return integrator


def make_context(built, platform: str | None = None, precision: str | None = None,
                 threads: int | None = None) -> openmm.Context:
    """A Context for a BuiltSystem at its built positions (velocities at the scene's temperature)."""
    run = built.scene.run
    plat, props = get_platform(platform or run.platform,
                               precision if platform else run.precision,
                               threads if platform else run.threads)
    context = openmm.Context(built.system, make_integrator(built.scene), plat, props)
    context.setPositions(built.positions)
    d = built.scene.dynamics
    if d.temperature > 0:
        context.setVelocitiesToTemperature(kelvin(d.temperature), d.seed)
    return context


class WallDriver:
    """Moves the wall at constant velocity, as an OpenMM reporter.

    Every ``interval`` steps it sets ``wall_moving_z`` to its exact value at the
    middle of the next chunk, z(t) = z0 + v (t - t0); within a chunk the wall
    stands still.  The largest error of the wall position is |v| dt interval / 2
    (2.5e-7 sigma at the study's v = -1e-4, dt = 5e-4 and the default 10
    steps).  With openmm.app.Simulation, call ``attach(simulation)``: it sets
    the first chunk's position and appends the driver to the reporters.
    """

    def __init__(self, z0: float, v: float, interval: int, t0: float = 0.0):
        self.z0, self.v, self.interval, self.t0 = z0, v, interval, t0

    @classmethod
    def for_scene(cls, built) -> "WallDriver":
        w = built.scene.walls
        return cls(built.wall_z0[1], w.v, w.update_interval)

    def attach(self, simulation) -> "WallDriver":
        self.apply(simulation.context, simulation.integrator.getStepSize(),
                   simulation.context.getState().getTime())
        simulation.reporters.append(self)
        return self

    def position(self, time: float) -> float:
        return self.z0 + self.v * (time - self.t0)

    def describeNextReport(self, simulation):
        steps = self.interval - simulation.currentStep % self.interval
        return {"steps": steps, "periodic": False, "include": []}

    def report(self, simulation, state):
        self.apply(simulation.context, simulation.integrator.getStepSize(), state.getTime())

    def apply(self, context: openmm.Context, dt, time) -> None:
        dt = _ps(dt)
        context.setParameter("wall_moving_z", self.position(_ps(time) + 0.5 * self.interval * dt))


def _ps(value) -> float:
    """A time as a float in ps (= tau), whether it carries OpenMM units or not."""
    return value.value_in_unit(openmm.unit.picosecond) if hasattr(value, "value_in_unit") else float(value)
