"""omm_coreshell: a thin cylindrical shell compressed over a rigid core, in OpenMM.

The package in layers, each importing only those above it in this list:

- ``model``: the scene (``load_scene``), the lattice, the OpenMM System (``build_system``);
- ``run``: platforms, the integrator, reporters, the run folder, the runner (``run_scene``), releases;
- ``analysis``: shapes, modes, per-bead energies, response curves, relaxation, pictures;
- ``sweep``: sweeps on Dask, their tables and mode maps;
- ``study``: the study's experiments at a size; ``validation``: the model in LAMMPS;
- ``cli``: the ``omm-coreshell`` command line, a thin layer over the above.

This module is the front door: the names most scripts need.  A scene built and handed to
OpenMM's own Simulation, with the reporters the model needs attached (the moving wall here):

>>> import omm_coreshell as oc
>>> scene = oc.scene_from_dict(
...     {
...         "shell": {"R0": 4.0, "L0": 8.0},
...         "walls": {"v": -0.01, "target": 0.9},
...         "run": {"platform": "Reference"},
...     }
... )
>>> scene.shell.n_beads, round(scene.shell.bending_stiffness, 2)
(250, 991.88)
>>> sim = oc.make_simulation(scene)
>>> sim.system.getNumParticles(), [type(r).__name__ for r in sim.reporters]
(250, ['WallReporter'])
>>> sim.step(100)  # doctest: +SKIP

a shipped scene by name (``omm-coreshell scenes`` lists them; a path works too):

>>> "demo" in oc.shipped_scenes(), oc.load_scene("demo").shell.n_beads
(True, 1786)

and a run folder opened for a notebook (``omm-coreshell run demo --out runs/demo``):

>>> run = oc.open_run("runs/demo")  # doctest: +SKIP
>>> run.n_frames, run.L_over_L0(-1), run.report["F_wall"].max()  # doctest: +SKIP
>>> ax = run.plot_unrolled(-1)  # doctest: +SKIP
"""

from importlib import metadata as _metadata

from .analysis.run_data import RunData, open_run
from .model.forces import GROUPS, BuiltSystem, build_system
from .model.lattice import ShellLattice
from .model.scene import Scene, SceneError, dump_scene, load_scene, replace, scene_from_dict
from .model.shipped import copy_scene, shipped_scenes
from .run.drivers import PermanentSetReporter, WallReporter
from .run.folder import RunFolderError, read_status
from .run.platform import get_platform, make_context, make_integrator
from .run.reporters import CheckpointReporter, CSVReporter, ProgressReporter
from .run.runner import Run, run_scene
from .run.sampling import COLUMNS, SimulationBlowup
from .run.simulation import make_simulation

__all__ = [
    "GROUPS",
    "BuiltSystem",
    "build_system",
    "ShellLattice",
    "Scene",
    "SceneError",
    "dump_scene",
    "load_scene",
    "replace",
    "scene_from_dict",
    "shipped_scenes",
    "copy_scene",
    "RunFolderError",
    "read_status",
    "get_platform",
    "make_context",
    "make_integrator",
    "COLUMNS",
    "CheckpointReporter",
    "CSVReporter",
    "PermanentSetReporter",
    "ProgressReporter",
    "SimulationBlowup",
    "WallReporter",
    "Run",
    "run_scene",
    "make_simulation",
    "RunData",
    "open_run",
    "__version__",
]

try:  # the version lives in pyproject.toml alone
    __version__ = _metadata.version("omm_coreshell")
except _metadata.PackageNotFoundError:  # pragma: no cover - a source tree that was never installed
    __version__ = "0+unknown"
