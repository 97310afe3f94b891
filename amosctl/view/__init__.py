"""Figures of a run, in the style of the paper's (Figures 4, 7, 9 and A3): legs R1..L3 top to bottom,
time in seconds with the controller step above, axis labels with units.

Two modules, kept apart so that other callers (an experiment suite with its own data) reuse the drawing:

- :mod:`amosctl.view.plots`: pure drawing. Each function takes one small dataclass of arrays and returns a
  matplotlib :class:`~matplotlib.figure.Figure` on the non-interactive Agg canvas; nothing is written,
  shown or set globally (pyplot is never imported, so no window can open).
- :mod:`amosctl.view.series`: a log read into those dataclasses (what each panel needs, and why a panel
  the log cannot feed is left out).

Writing the images is the app layer's (:mod:`amosctl.app.plot`), through :mod:`amosctl.outputs`.
Importing this package imports neither matplotlib nor mcap; they load when a figure is drawn or a log read.
"""

from __future__ import annotations
