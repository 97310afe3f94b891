"""Experiments: many runs of one kind, spread over cores or a cluster, each result cached.

:mod:`amosctl.experiments.sweep` runs a list of cells (plain data) through a cell function, serially, on
a local process pool or on Ray, in cell order; :mod:`amosctl.experiments.cache` keeps each finished cell
so an interrupted sweep resumes; :mod:`amosctl.experiments.run_cell` is a cell that is one
:func:`amosctl.app.run`. Importing this package loads nothing heavy. See docs/sweeps.md.
"""
