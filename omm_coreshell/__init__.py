"""omm_coreshell: a thin cylindrical shell compressed over a rigid core, in OpenMM.

Modules: ``scene`` (validated parameters from TOML), ``lattice`` (the
triangular lattice on a cylinder, numpy), ``build`` (the OpenMM System),
``dynamics`` (platform, integrator, moving wall), ``reporters`` (report.csv,
checkpoints, progress), ``run`` (the runner and its run folder), ``cli``.
"""
from .build import GROUPS, BuiltSystem, build_system
from .dynamics import WallDriver, get_platform, make_context, make_integrator
from .lattice import ShellLattice
from .reporters import COLUMNS, Checkpointer, ProgressBar, ReportCSV, SimulationBlowup
from .run import Run, RunFolderError, run_scene
from .scene import Scene, SceneError, dump_scene, load_scene, replace, scene_from_dict

__version__ = "0.1.0"
