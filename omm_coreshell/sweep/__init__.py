"""Parameter sweeps: the sweep file and its points (``spec``), running them on Dask (``execute``),
one table of their results (``collect``) and the mode map (``modemap``)."""
