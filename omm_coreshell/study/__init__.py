"""The study's experiments at a chosen size: the study's tables (``tables``), the scenes of an
experiment at a size (``scaling``), the table of experiments and the running (``experiments``) and
their figures (``figures``)."""
