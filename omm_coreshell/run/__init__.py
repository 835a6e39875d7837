"""Running a model: platforms and the integrator (``platform``), the reporters that drive and record
a Simulation (``reporters``), the run folder on disk (``folder``), the runner (``runner``) and the
release of a compression (``release``), and the runs of the quasistatic and adaptive protocols
(``protocols``, on ``relax``, ``quasistatic`` and ``adaptive``).  Imports from ``model`` only."""

from . import protocols  # noqa: F401  (registers the protocols' runs with runner.Run)
