"""The model: the validated scene (``scene``), the lattice on a cylinder (``lattice``), the OpenMM
System of the shell (``forces``) and the rule of the permanent set (``plasticity``).  Imports
nothing from the rest of the package."""
