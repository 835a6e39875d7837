"""Reading runs: the shell in lattice coordinates (``shape``), modes (``modes``), per-bead energies
(``energy_map``), response curves (``response``), the relaxation after a release (``relaxation``),
a run folder's tables and pictures (``pipeline``), summaries of those tables (``summaries``: mode
onsets, the force curve in numbers), figures (``plot``, ``movie``), a run folder as
one object (``run_data``: ``open_run``), files for OVITO and ParaView (``export``).  Imports from
``model`` and ``run`` only."""
