"""The study's experiments at a chosen size: their tables, runner and figures (``experiments``)."""
