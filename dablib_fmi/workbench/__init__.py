"""The benchmark workbench (docs/workbench.md): run plans, worker runs, manifest and resume,
executors (process pool, Dask), hidden data sets, PICalc scoring and plots, and the
``benchmark``/``hidden``/``score`` sub-commands.

Imports the model, the simulation and the FMI host; pyarrow, dask and matplotlib only where
they are used.
"""
