"""The model: the validated scene and the one way to change it (``schema``), scene files (``scene``:
TOML in and out), the lattice on a cylinder (``lattice``), the OpenMM
System of the shell (``forces``) and the rule of the permanent set (``plasticity``).  Imports
nothing from the rest of the package."""
