"""Figure kinds the paper's experiments need beyond a single run's panels (:mod:`amosctl.view.plots`).

Pure functions like the view room's: plain data in (dataclasses of lists), a matplotlib Figure on the Agg
canvas out (``amosctl.view.plots.new_figure``; pyplot is never imported). The experiment definitions
(:mod:`amosctl.experiments.definitions`) turn a sweep's results into these dataclasses; writing the files
is :mod:`amosctl.app.experiment`'s.

* :func:`plot_curves`: one or more panels of y against a swept parameter (CPG frequency and speed vs MI,
  Figure 3B; energy per metre vs MI per ground, Figure 8), each point a median with its spread, marked
  points (the cheapest MI) and points drawn hollow (stuck cells);
* :func:`plot_gait_grid`: a gait diagram per MI in one figure (Figures 4 and A3);
* :func:`plot_traces`: stacked time series with thresholds and event marks (S/E and joint angles,
  Figures 7, 9, 10 to 12; forward-model weights, Figure 6B);
* :func:`plot_loops`: input/output loops (the forward model's hysteresis, Figure 6C);
* :func:`plot_conditions`: one bar per condition (with/without local leg control or backbone, Figures
  11, 12 and A5).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from amosctl.view.plots import DEFAULT_SIZE_PX, Size, new_figure

if TYPE_CHECKING:
    from matplotlib.figure import Figure

Num = float | None


@dataclass(frozen=True, slots=True)
class Curve:
    """One line of a curve panel: medians at ``x`` with the spread ``lo``..``hi`` (None: no value)."""

    label: str
    x: Sequence[float]
    y: Sequence[Num]
    lo: Sequence[Num] | None = None
    hi: Sequence[Num] | None = None
    hollow: Sequence[bool] | None = None
    """Points drawn hollow and named in the legend as such (a stuck cell)."""
    marked: float | None = None
    """The x of a point to ring (the cheapest MI)."""


@dataclass(frozen=True, slots=True)
class CurvePanel:
    title: str
    xlabel: str
    ylabel: str
    curves: tuple[Curve, ...]
    log_y: bool = False


def _pts(x: Sequence[float], y: Sequence[Num]) -> tuple[list[float], list[float]]:
    keep = [(a, b) for a, b in zip(x, y, strict=True) if b is not None and math.isfinite(b)]
    return [a for a, _ in keep], [b for _, b in keep]


def plot_curves(panels: Sequence[CurvePanel], *, title: str, size_px: Size = DEFAULT_SIZE_PX) -> Figure:
    """Panels side by side (two rows when more than two) of medians with their spread."""
    fig = new_figure(size_px)
    n = len(panels)
    cols = n if n <= 2 else math.ceil(n / 2)
    rows = 1 if n <= 2 else 2
    for i, panel in enumerate(panels):
        ax = fig.add_subplot(rows, cols, i + 1)
        for k, c in enumerate(panel.curves):
            colour = f"C{k}"
            xs, ys = _pts(c.x, c.y)
            ax.plot(xs, ys, "-o", color=colour, label=c.label, markersize=4)
            if c.lo is not None and c.hi is not None:
                for x, lo, hi in zip(c.x, c.lo, c.hi, strict=True):
                    if lo is not None and hi is not None and math.isfinite(lo) and math.isfinite(hi):
                        ax.plot([x, x], [lo, hi], color=colour, alpha=0.5, linewidth=1.5)
            if c.hollow is not None:
                hx = [x for x, y, h in zip(c.x, c.y, c.hollow, strict=True) if h and y is not None]
                hy = [y for y, h in zip(c.y, c.hollow, strict=True) if h and y is not None]
                if hx:
                    ax.plot(hx, hy, "x", color="black", markersize=9, label=f"{c.label}: stuck")
            if c.marked is not None:
                my = [y for x, y in zip(c.x, c.y, strict=True) if x == c.marked and y is not None]
                if my:
                    ax.plot([c.marked], my[:1], "o", markersize=14, markerfacecolor="none", color="red",
                            label=f"{c.label}: cheapest MI {c.marked:g}")  # fmt: skip
        if panel.log_y:
            ax.set_yscale("log")
        ax.set_title(panel.title, fontsize=10)
        ax.set_xlabel(panel.xlabel)
        ax.set_ylabel(panel.ylabel)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="best")
    fig.suptitle(title, fontsize=11)
    return fig


@dataclass(frozen=True, slots=True)
class GaitStrip:
    """One gait diagram: swing flags per leg (R1..L3), from ``t0`` in steps of ``step_s``."""

    title: str
    swing: Sequence[Sequence[bool]]
    t0: float
    step_s: float
    legs: tuple[str, ...] = ("R1", "R2", "R3", "L1", "L2", "L3")


def plot_gait_grid(strips: Sequence[GaitStrip], *, title: str, size_px: Size = DEFAULT_SIZE_PX) -> Figure:
    """A gait diagram per strip (black: swing, white: stance), laid out in two columns."""
    fig = new_figure(size_px)
    n = max(1, len(strips))
    cols = 1 if n < 4 else 2
    rows = math.ceil(n / cols)
    for i, strip in enumerate(strips):
        ax = fig.add_subplot(rows, cols, i + 1)
        for row, flags in enumerate(strip.swing):
            start = None
            spans = []
            for k, f in enumerate([*flags, False]):
                if f and start is None:
                    start = k
                elif not f and start is not None:
                    spans.append((strip.t0 + start * strip.step_s, (k - start) * strip.step_s))
                    start = None
            ax.broken_barh(spans, (len(strip.legs) - 1 - row + 0.1, 0.8), facecolors="black")
        length = max((len(f) for f in strip.swing), default=0)
        ax.set_xlim(strip.t0, strip.t0 + length * strip.step_s)
        ax.set_ylim(0, len(strip.legs))
        ax.set_yticks([len(strip.legs) - 1 - r + 0.5 for r in range(len(strip.legs))])
        ax.set_yticklabels(strip.legs, fontsize=6)
        ax.set_title(strip.title, fontsize=8, loc="left")
        ax.tick_params(axis="x", labelsize=6)
    fig.suptitle(title, fontsize=11)
    return fig


@dataclass(frozen=True, slots=True)
class TracePanel:
    """One panel of :func:`plot_traces`: lines over time, horizontal reference lines, event marks."""

    title: str
    ylabel: str
    t: Sequence[float]
    lines: dict[str, Sequence[Num]]
    hlines: dict[str, float] = field(default_factory=dict)
    marks: Sequence[tuple[float, str]] = ()
    """(t, label) of events drawn as vertical lines (a searching onset, the damage)."""
    step: bool = False
    """Draw the lines as steps (MI, a terrain class index)."""


def plot_traces(panels: Sequence[TracePanel], *, title: str, size_px: Size = DEFAULT_SIZE_PX) -> Figure:
    """Panels stacked over one shared time axis (s)."""
    fig = new_figure(size_px)
    axes = fig.subplots(max(1, len(panels)), 1, sharex=True, squeeze=False)[:, 0]
    for ax, panel in zip(axes, panels, strict=False):
        for k, (label, ys) in enumerate(panel.lines.items()):
            xs, vals = _pts(panel.t, ys)
            if panel.step:
                ax.step(xs, vals, where="post", label=label, color=f"C{k}", linewidth=1)
            else:
                ax.plot(xs, vals, label=label, color=f"C{k}", linewidth=1)
        for label, y in panel.hlines.items():
            ax.axhline(y, linestyle="--", color="grey", linewidth=0.8, label=label)
        seen: set[str] = set()
        for t, label in panel.marks:
            ax.axvline(t, color="red", alpha=0.35, linewidth=0.8, label=None if label in seen else label)
            seen.add(label)
        ax.set_title(panel.title, fontsize=9, loc="left")
        ax.set_ylabel(panel.ylabel, fontsize=8)
        ax.grid(True, alpha=0.3)
        if panel.lines or panel.hlines:
            ax.legend(fontsize=6, loc="upper right", ncol=min(6, len(panel.lines) + len(panel.hlines) + 1))
    axes[-1].set_xlabel("time (s)")
    fig.suptitle(title, fontsize=11)
    return fig


@dataclass(frozen=True, slots=True)
class Loop:
    label: str
    x: Sequence[Num]
    y: Sequence[Num]


def plot_loops(
    loops: Sequence[Loop], *, title: str, xlabel: str, ylabel: str, size_px: Size = DEFAULT_SIZE_PX
) -> Figure:
    """Input/output loops on one set of axes."""
    fig = new_figure(size_px)
    ax = fig.add_subplot(1, 1, 1)
    for k, loop in enumerate(loops):
        pts = [(a, b) for a, b in zip(loop.x, loop.y, strict=True) if a is not None and b is not None]
        ax.plot([a for a, _ in pts], [b for _, b in pts], color=f"C{k}", label=loop.label, linewidth=1.2)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    ax.set_title(title, fontsize=11)
    return fig


@dataclass(frozen=True, slots=True)
class Bars:
    """One bar chart panel: a value per condition, with an optional reference line."""

    title: str
    ylabel: str
    labels: Sequence[str]
    values: Sequence[Num]
    reference: float | None = None
    reference_label: str = ""


def plot_conditions(panels: Sequence[Bars], *, title: str, size_px: Size = DEFAULT_SIZE_PX) -> Figure:
    """Bar panels side by side (a value per condition; a missing value is drawn as an empty slot)."""
    fig = new_figure(size_px)
    for i, panel in enumerate(panels):
        ax = fig.add_subplot(1, len(panels), i + 1)
        vals = [0.0 if v is None or not math.isfinite(v) else v for v in panel.values]
        ax.bar(range(len(vals)), vals, color=[f"C{k}" for k in range(len(vals))])
        ax.set_xticks(range(len(vals)))
        ax.set_xticklabels(panel.labels, rotation=20, fontsize=7, ha="right")
        if panel.reference is not None:
            ax.axhline(panel.reference, linestyle="--", color="red", label=panel.reference_label)
            ax.legend(fontsize=7)
        ax.set_title(panel.title, fontsize=9)
        ax.set_ylabel(panel.ylabel, fontsize=8)
        ax.grid(True, axis="y", alpha=0.3)
    fig.suptitle(title, fontsize=11)
    return fig


__all__ = [
    "Bars",
    "Curve",
    "CurvePanel",
    "GaitStrip",
    "Loop",
    "TracePanel",
    "plot_conditions",
    "plot_curves",
    "plot_gait_grid",
    "plot_loops",
    "plot_traces",
]
