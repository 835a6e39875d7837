"""OpenMM's own ``app.Simulation`` for a scene, set up as the package's runner sets up its own.

:func:`make_simulation` builds the scene's System, makes the Simulation on the scene's platform (or
the one given) with the scene's integrator, sets the built positions and the velocities at the
scene's temperature and seed, and attaches what the model needs while it runs:

- the :class:`~omm_coreshell.run.drivers.WallReporter` that moves the wall at ``walls.v``
  (where the scene has walls that move);
- the :class:`~omm_coreshell.run.drivers.PermanentSetReporter` that sets the rest angles of a
  ``plasticity = "permanent_set"`` shell.  A Simulation without it runs another model: the
  loading curve alone, an elastic-perfectly-plastic hinge that springs back.

So ``make_simulation(scene).step(n)`` follows the same trajectory as the runner's first n steps
(``Run``; tests/run/test_simulation.py checks it to the bit on Reference).  Add the reporters you
want (``CSVReporter(path, sim.built, interval)``, ``app.DCDReporter``) after these.
"""

from __future__ import annotations

from openmm import app

from ..model.forces import BuiltSystem, build_system
from ..model.scene import Scene
from .drivers import PermanentSetReporter, WallReporter
from .platform import get_platform, make_integrator, on_platform, set_initial_state

__all__ = ["make_simulation"]


def make_simulation(scene: Scene | BuiltSystem, platform: str | None = None) -> app.Simulation:
    """An ``openmm.app.Simulation`` of ``scene`` at its built positions, ready to ``step``.

    Parameters
    ----------
    scene : Scene, or the BuiltSystem of one (it is used as it is: ``platform`` must then be None
        or the scene's own)
    platform : OpenMM platform name, overriding run.platform (its precision and threads reset to
        the platform's defaults, as ``omm-coreshell run --platform`` does)

    Returns
    -------
    openmm.app.Simulation
        Its reporters are the WallReporter (if the scene's walls move) and the PermanentSetReporter
        (if ``shell.plasticity = "permanent_set"``), in the runner's order; its ``built`` attribute
        is the BuiltSystem (for ``CSVReporter`` and the analysis).
    """
    if isinstance(scene, BuiltSystem):
        built = scene
        if platform is not None and platform != built.scene.run.platform:
            raise ValueError(
                f"a BuiltSystem is built for run.platform = {built.scene.run.platform!r}; give its scene "
                f"to run it on {platform!r}"
            )
    else:
        built = build_system(on_platform(scene, platform))
    scene = built.scene
    r = scene.run
    plat, props = get_platform(r.platform, r.precision, r.threads)
    sim = app.Simulation(built.topology, built.system, make_integrator(scene), plat, props)
    set_initial_state(sim.context, built)
    if "wall_moving" in built.groups and scene.walls.v != 0:
        WallReporter.for_scene(built).attach(sim)
    if scene.shell.plasticity == "permanent_set":
        sim.reporters.append(PermanentSetReporter(built))
    sim.built = built
    return sim
