"""Independent checks of the model: the same shell in LAMMPS (``lammps``)."""
