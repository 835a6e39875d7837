"""Running a model: platforms and the integrator (``platform``), the reporters that drive and record
a Simulation (``reporters``), the run folder on disk (``folder``), the runner (``runner``) and the
release of a compression (``release``).  Imports from ``model`` only."""
