"""Reading runs: the shell in lattice coordinates (``shape``), modes (``modes``), per-bead energies
(``energy_map``), response curves (``response``), the relaxation after a release (``relaxation``),
a run folder's tables and pictures (``pipeline``), figures (``plot``, ``movie``).  Imports from
``model`` and ``run`` only."""
