"""Pure drawing: one dataclass of arrays in, one matplotlib Figure out, for each panel of ``amosctl plot``.

The figures follow the paper's: the gait diagram as Figures 4, 9G and A3 (legs R1..L3 top to bottom, black
boxes = swing, white = stance); MI and the terrain class as Figure 9A,B; the accumulated errors S (black)
and E (red) per leg as Figures 7C,G and 9C; a leg's TC, CTr and FTi angles as Figures 7D-F and 9D-F. Time
runs in seconds on the bottom axis and in controller steps on the top axis (the paper counts steps; one step
is ``step_s``, 0.0372 s on AMOS II).

Every function draws on a fresh :class:`~matplotlib.figure.Figure` with an explicit Agg canvas (no pyplot,
no global backend, never a window), so callers in a notebook, a test or a sweep get the same result and
save it however they like (``fig.savefig``). Sizes are in pixels at :data:`DPI`, so a saved image has
exactly the requested size. Long series are thinned for drawing only (:func:`envelope`: each bucket's
minimum and maximum, so no peak disappears); whatever a caller computes (onsets, energy) comes from the full
data it passes in.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from amosctl.robot import DEFAULT_STEP_S, LEG_NAMES, TERRAIN_CLASSES

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

DPI = 100
"""Dots per inch of every figure: a size in pixels is ``figsize * DPI``."""
DEFAULT_SIZE_PX = (1600, 900)
"""(width, height) of a figure in pixels when the caller gives none."""
MAX_DRAWN_POINTS = 4000
"""A line of more samples than this is drawn as its min/max envelope over this many buckets' worth."""

Size = tuple[int, int]
FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

SEARCHING_COLOUR = "black"
ELEVATION_COLOUR = "tab:red"
"""Figure 9C: o_S black, o_E red."""
_ONSET_STYLE = (("searching", SEARCHING_COLOUR, "v"), ("elevation", ELEVATION_COLOUR, "^"))
"""(onset kind, colour, marker): searching points down (the leg reaches down), elevation up."""
JOINT_NAMES = ("TC", "CTr", "FTi")


# ----------------------------------------------------------------------------------------------- data


@dataclass(frozen=True, slots=True)
class TimeBase:
    """How log time maps to controller steps, for the step axis on top of every time plot."""

    step_s: float = DEFAULT_STEP_S
    start_step: int = 0
    """The step at ``start_t``."""
    start_t: float = 0.0
    """Log time (s) of ``start_step``."""

    def to_step(self, t: FloatArray) -> FloatArray:
        """Log time (s) -> step (approximate on a body whose steps were not evenly paced)."""
        return self.start_step + (np.asarray(t, dtype=float) - self.start_t) / self.step_s

    def to_time(self, step: FloatArray) -> FloatArray:
        """Step -> log time (s)."""
        return self.start_t + (np.asarray(step, dtype=float) - self.start_step) * self.step_s


@dataclass(frozen=True, slots=True)
class GaitDiagram:
    """Per-step swing flags of six legs (Figures 4 and A3): one row per step, columns in ``legs`` order."""

    t: FloatArray
    """(steps,) log time of each row (s)."""
    swing: BoolArray
    """(steps, legs) True = foot in the air (swing)."""
    known: BoolArray
    """(steps, legs) False where the body gave no reading (drawn hatched grey)."""
    timebase: TimeBase = field(default_factory=TimeBase)
    legs: tuple[str, ...] = LEG_NAMES
    """Row labels, top to bottom."""
    title: str = "gait diagram (black: swing, white: stance)"


@dataclass(frozen=True, slots=True)
class TerrainSpan:
    """The stable terrain class (the one choosing the gait) over one stretch of log time."""

    start_t: float
    end_t: float
    label: str


@dataclass(frozen=True, slots=True)
class MiTerrain:
    """MI and the terrain class over time (Figure 9A,B). Either part may be absent."""

    t: FloatArray
    """(steps,) log time (s)."""
    mi: FloatArray | None
    """(steps,) the CPG's modulatory input; None when not known."""
    spans: tuple[TerrainSpan, ...] = ()
    """The stable class, from the log's ``terrain`` events."""
    classified: tuple[tuple[float, str], ...] = ()
    """(log time, class) of every classified frame (``terrain_label`` events)."""
    classes: tuple[str, ...] = TERRAIN_CLASSES
    """The class axis, bottom to top; a label not in it is appended."""
    timebase: TimeBase = field(default_factory=TimeBase)


@dataclass(frozen=True, slots=True)
class Onset:
    """A reflex becoming active: ``kind`` is ``searching`` or ``elevation``."""

    t: float
    leg: str
    kind: str


@dataclass(frozen=True, slots=True)
class Reflexes:
    """Accumulated errors S (searching) and E (elevation) per leg with their thresholds and onsets
    (Figures 7C,G and 9C)."""

    t: FloatArray
    s: FloatArray
    """(steps, legs) S."""
    e: FloatArray
    """(steps, legs) E."""
    searching_threshold: float | None
    elevation_threshold: float | None
    onsets: tuple[Onset, ...] = ()
    legs: tuple[str, ...] = LEG_NAMES
    timebase: TimeBase = field(default_factory=TimeBase)


@dataclass(frozen=True, slots=True)
class JointAngles:
    """One leg's TC, CTr and FTi angles (Figures 7D-F, 9D-F), in degrees."""

    leg: str
    t: FloatArray
    commanded_deg: FloatArray
    """(steps, 3) the angles sent, TC, CTr, FTi."""
    measured_deg: FloatArray | None = None
    """(steps, 3) the angles the body reported (NaN where it did not); None when it never did."""
    timebase: TimeBase = field(default_factory=TimeBase)


@dataclass(frozen=True, slots=True)
class Power:
    """Electrical power and the energy spent since the start of the series."""

    t: FloatArray
    power_w: FloatArray
    """(steps,) W; NaN where unknown."""
    energy_j: FloatArray
    """(steps,) cumulative J (unknown steps add nothing)."""
    source: str = "supply current x 5 V"
    timebase: TimeBase = field(default_factory=TimeBase)


@dataclass(frozen=True, slots=True)
class BodyPath:
    """The trunk's horizontal path in world coordinates (m)."""

    t: FloatArray
    x: FloatArray
    y: FloatArray


# ------------------------------------------------------------------------------------------- helpers


def envelope(
    t: FloatArray, y: FloatArray, max_points: int = MAX_DRAWN_POINTS
) -> tuple[FloatArray, FloatArray]:
    """(t, y) thinned for drawing: ``y`` (steps,) or (steps, k) as each bucket's minimum then maximum, so
    a line of ``max_points`` or fewer points still shows every peak. Unchanged when already short."""
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    n = len(t)
    if n <= max_points:
        return t, y
    size = math.ceil(n / (max_points // 2))
    buckets = math.ceil(n / size)
    pad = buckets * size - n
    shape = (buckets, size, *y.shape[1:])
    yp = np.concatenate([y, np.full((pad, *y.shape[1:]), np.nan)]).reshape(shape)
    tp = np.concatenate([t, np.full(pad, t[-1])]).reshape(buckets, size)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # an all-NaN bucket is simply not drawn
        lo, hi = np.nanmin(yp, axis=1), np.nanmax(yp, axis=1)
    t_out = np.stack([tp[:, 0], tp[:, -1]], axis=1).reshape(-1)
    y_out = np.stack([lo, hi], axis=1).reshape(-1, *y.shape[1:])
    return t_out, y_out


def runs(flags: BoolArray) -> list[tuple[int, int]]:
    """(start, stop) index pairs of the stretches where ``flags`` is True (stop exclusive)."""
    f = np.concatenate([[False], np.asarray(flags, dtype=bool), [False]]).astype(np.int8)
    edges = np.flatnonzero(np.diff(f))
    return list(zip(edges[::2].tolist(), edges[1::2].tolist(), strict=True))


def new_figure(size_px: Size = DEFAULT_SIZE_PX) -> Figure:
    """A Figure of ``size_px`` pixels at :data:`DPI` on its own Agg canvas (never a window)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    w, h = size_px
    fig = Figure(figsize=(w / DPI, h / DPI), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _time_axes(
    fig: Figure, rows: int, timebase: TimeBase, *, heights: Sequence[float] | None = None
) -> list[Axes]:
    """``rows`` axes sharing one time axis: seconds at the bottom, steps on top of the first."""
    axes = fig.subplots(rows, 1, sharex=True, squeeze=False, gridspec_kw={"height_ratios": heights})[:, 0]
    top = axes[0].secondary_xaxis("top", functions=(timebase.to_step, timebase.to_time))
    top.set_xlabel(f"time (steps; 1 step = {timebase.step_s:g} s)")
    axes[-1].set_xlabel("time (s)")
    for ax in axes:
        ax.grid(True, axis="x", alpha=0.3)
    return list(axes)


def _span(ax: Axes, t: FloatArray) -> None:
    if len(t):
        ax.set_xlim(float(t[0]), float(t[-1]) if len(t) > 1 else float(t[0]) + 1.0)


# ------------------------------------------------------------------------------------------- figures


def plot_gait(data: GaitDiagram, *, size_px: Size = DEFAULT_SIZE_PX) -> Figure:
    """The gait diagram: a row per leg (``data.legs`` top to bottom), a black box per swing, white stance,
    hatched grey where the body gave no reading (Figures 4, 9G and A3)."""
    fig = new_figure(size_px)
    (ax,) = _time_axes(fig, 1, data.timebase)
    step_s = data.timebase.step_s
    t = np.asarray(data.t, dtype=float)
    n_legs = len(data.legs)
    for row, _leg in enumerate(data.legs):
        y = n_legs - 1 - row  # the first leg on top
        swing = [(float(t[a]), float(t[b - 1] - t[a]) + step_s) for a, b in runs(data.swing[:, row])]
        ax.broken_barh(swing, (y - 0.4, 0.8), facecolors="black", edgecolors="none")
        unknown = [(float(t[a]), float(t[b - 1] - t[a]) + step_s) for a, b in runs(~data.known[:, row])]
        if unknown:
            ax.broken_barh(unknown, (y - 0.4, 0.8), facecolors="0.85", edgecolors="0.6", hatch="//")
    ax.set_yticks(range(n_legs), list(reversed(data.legs)))
    ax.set_ylim(-0.6, n_legs - 0.4)
    ax.set_ylabel("leg")
    ax.set_title(data.title)
    if len(t):
        ax.set_xlim(float(t[0]), float(t[-1]) + step_s)
    return fig


def plot_mi_terrain(data: MiTerrain, *, size_px: Size = DEFAULT_SIZE_PX) -> Figure:
    """The terrain class (stable class as a line, each classified frame as a dot) above MI (Figure 9A,B);
    only MI when the data has no terrain class, only the class when it has no MI."""
    fig = new_figure(size_px)
    has_terrain = bool(data.spans or data.classified)
    has_mi = data.mi is not None
    rows = int(has_terrain) + int(has_mi)
    axes = _time_axes(fig, max(rows, 1), data.timebase, heights=[1.0, 1.4] if rows == 2 else None)
    if has_terrain:
        ax = axes[0]
        classes = list(data.classes)
        for label in [s.label for s in data.spans] + [c for _, c in data.classified]:
            if label not in classes:
                classes.append(label)
        if data.classified:
            ct = np.array([c[0] for c in data.classified])
            cy = np.array([classes.index(c[1]) for c in data.classified])
            ax.plot(ct, cy, ".", color="0.55", markersize=3, label="classified frame")
        for span in data.spans:
            y = classes.index(span.label)
            ax.plot([span.start_t, span.end_t], [y, y], color="tab:blue", linewidth=4, solid_capstyle="butt")
        if data.spans:
            ax.plot([], [], color="tab:blue", linewidth=4, label="stable class (chooses the gait)")
        ax.set_yticks(range(len(classes)), classes)
        ax.set_ylim(-0.5, len(classes) - 0.5)
        ax.set_ylabel("terrain class")
        ax.legend(loc="upper right", fontsize="small")
    if has_mi:
        ax = axes[-1]
        assert data.mi is not None
        t, mi = envelope(data.t, data.mi)
        ax.plot(t, mi, color="black", linewidth=1.2)
        ax.set_ylabel("MI (modulatory input)")
        finite = mi[np.isfinite(mi)]
        lo, hi = (float(finite.min()), float(finite.max())) if len(finite) else (0.0, 0.2)
        pad = max(0.02, 0.1 * (hi - lo))
        ax.set_ylim(lo - pad, hi + pad)
    title = {(True, True): "terrain class and MI", (False, True): "MI", (True, False): "terrain class"}
    axes[0].set_title(title.get((has_terrain, has_mi), "MI and terrain class: no data"))
    _span(axes[-1], np.asarray(data.t))
    return fig


def plot_reflexes(data: Reflexes, *, size_px: Size = DEFAULT_SIZE_PX) -> Figure:
    """Per leg (rows top to bottom): S (black) and E (red), their thresholds dashed, and an onset marker
    (a triangle: down for searching, up for elevation) at every onset in ``data.onsets``."""
    fig = new_figure(size_px)
    axes = _time_axes(fig, len(data.legs), data.timebase)
    t, s = envelope(data.t, data.s)
    _, e = envelope(data.t, data.e)
    for row, (ax, leg) in enumerate(zip(axes, data.legs, strict=True)):
        ax.plot(t, s[:, row], color=SEARCHING_COLOUR, linewidth=1.0, label="S (searching)")
        ax.plot(t, e[:, row], color=ELEVATION_COLOUR, linewidth=1.0, label="E (elevation)")
        if data.searching_threshold is not None:
            ax.axhline(data.searching_threshold, color=SEARCHING_COLOUR, linestyle="--", linewidth=0.8)
        if data.elevation_threshold is not None:
            ax.axhline(data.elevation_threshold, color=ELEVATION_COLOUR, linestyle="--", linewidth=0.8)
        for kind, colour, marker in _ONSET_STYLE:
            times = [o.t for o in data.onsets if o.leg == leg and o.kind == kind]
            if times:
                level = data.searching_threshold if kind == "searching" else data.elevation_threshold
                y = np.full(len(times), level if level is not None else 0.0)
                ax.plot(times, y, linestyle="none", marker=marker, color=colour, markersize=7,
                        markerfacecolor="none", markeredgewidth=1.5, label=f"{kind} onset")  # fmt: skip
        ax.set_ylabel(f"{leg}\n(unit)", rotation=0, ha="right", va="center")
    axes[0].set_title(
        "accumulated errors S (black) and E (red) per leg; dashed: thresholds; triangles: onsets "
        f"({sum(o.kind == 'searching' for o in data.onsets)} searching, "
        f"{sum(o.kind == 'elevation' for o in data.onsets)} elevation)"
    )
    handles: dict[str, object] = {}
    for ax in axes:
        for h, label in zip(*ax.get_legend_handles_labels(), strict=True):
            handles.setdefault(label, h)
    axes[0].legend(list(handles.values()), list(handles), loc="upper right", fontsize="small", ncols=4)
    _span(axes[-1], np.asarray(data.t))
    return fig


def plot_joints(data: JointAngles, *, size_px: Size = DEFAULT_SIZE_PX) -> Figure:
    """One leg's TC, CTr and FTi angles (rows), commanded (black) and measured (blue) where known."""
    fig = new_figure(size_px)
    axes = _time_axes(fig, 3, data.timebase)
    t, cmd = envelope(data.t, data.commanded_deg)
    meas = None
    if data.measured_deg is not None:
        _, meas = envelope(data.t, data.measured_deg)
    for j, (ax, joint) in enumerate(zip(axes, JOINT_NAMES, strict=True)):
        ax.plot(t, cmd[:, j], color="black", linewidth=1.0, label="commanded")
        if meas is not None:
            ax.plot(t, meas[:, j], color="tab:blue", linewidth=1.0, alpha=0.8, label="measured")
        ax.set_ylabel(f"{joint} (deg)")
    axes[0].legend(loc="upper right", fontsize="small")
    what = "commanded and measured" if meas is not None else "commanded (the log has no measured angles)"
    axes[0].set_title(f"{data.leg} joint angles, {what}")
    _span(axes[-1], np.asarray(data.t))
    return fig


def plot_power(data: Power, *, size_px: Size = DEFAULT_SIZE_PX) -> Figure:
    """Electrical power (top) and the energy spent since the start (bottom)."""
    fig = new_figure(size_px)
    top, bottom = _time_axes(fig, 2, data.timebase)
    t, p = envelope(data.t, data.power_w)
    top.plot(t, p, color="black", linewidth=0.8)
    top.set_ylabel("power (W)")
    te, energy = envelope(data.t, data.energy_j)
    bottom.plot(te, energy, color="black", linewidth=1.2)
    bottom.set_ylabel("energy (J)")
    total = float(data.energy_j[-1]) if len(data.energy_j) else 0.0
    top.set_title(f"electrical power ({data.source}) and cumulative energy: {total:.1f} J")
    _span(bottom, np.asarray(data.t))
    return fig


def plot_path(data: BodyPath, *, size_px: Size = DEFAULT_SIZE_PX) -> Figure:
    """The trunk's path seen from above, coloured by time, start and end marked, equal axis scales."""
    fig = new_figure(size_px)
    ax = fig.subplots()
    x, y = np.asarray(data.x, dtype=float), np.asarray(data.y, dtype=float)
    t = np.asarray(data.t, dtype=float)
    if len(x) > MAX_DRAWN_POINTS:
        keep = np.linspace(0, len(x) - 1, MAX_DRAWN_POINTS).astype(int)
        x, y, t = x[keep], y[keep], t[keep]
    points = ax.scatter(x, y, c=t, s=4, cmap="viridis")
    ax.plot(x, y, color="0.6", linewidth=0.6, zorder=0)
    ok = np.isfinite(x) & np.isfinite(y)
    if ok.any():
        ax.plot(x[ok][0], y[ok][0], "o", color="tab:green", label="start")
        ax.plot(x[ok][-1], y[ok][-1], "s", color="tab:red", label="end")
        ax.legend(loc="best", fontsize="small")
    fig.colorbar(points, ax=ax, label="time (s)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title("body path (trunk, from above)")
    ax.grid(True, alpha=0.3)
    return fig
