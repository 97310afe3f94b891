"""Figures of a logged run, written as image files: the use case behind ``amosctl plot``.

The log is read with the hardened reader (a damaged, unfinished or foreign file is one clear LogError),
turned into panel data by :mod:`amosctl.view.series` and drawn by :mod:`amosctl.view.plots`; this module
only decides the files and writes them, each through the one output guard (:mod:`amosctl.outputs`): every
path is checked before anything is drawn, an existing file is replaced only when it is an amosctl plot
image (or with ``force``), and each image goes to an exclusive temporary file renamed over its target.

The stance rule of the gait diagram and the S/E thresholds are the logged profile's
(``controller.preprocessing``, ``controller.local_leg``), so the figures show what the controller used; a
log without a readable profile gets the defaults, and the result says so.
"""

from __future__ import annotations

import io
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

from amosctl.errors import AmosError, ConfigError

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from amosctl.runtime.controller.config import ControllerConfig

ImageFormat = Literal["png", "svg"]
IMAGE_FORMATS: tuple[str, ...] = ("png", "svg")
MIN_SIZE_PX = (320, 240)
MAX_SIZE_PX = (8000, 8000)
"""Bounds of a figure's size in pixels: smaller is unreadable, larger a memory hazard (a 8000 x 8000 RGBA
canvas is 256 MB)."""


@dataclass(slots=True)
class PlotRequest:
    """What to draw, as on ``amosctl plot``'s command line."""

    log: str
    out: str | None = None
    """The folder the figures go into; None: ``<log stem>-plots`` next to the log."""
    leg: str = "R1"
    """The leg whose joint angles are drawn."""
    format: str = "png"
    size_px: tuple[int, int] = (1600, 900)
    """(width, height) of every figure, pixels."""
    skip_s: float | None = None
    """Seconds to leave out after the first step."""
    until_s: float | None = None
    """Stop at this log time (s)."""
    force: bool = False
    """Replace existing files even when they are not amosctl plot images."""


@dataclass(frozen=True, slots=True)
class PlotResult:
    """What was drawn and written, what was left out and why."""

    log: str
    out: str
    files: dict[str, str]
    """Panel name -> the file written."""
    skipped: dict[str, str]
    """Panel name -> why it is not drawn."""
    notes: tuple[str, ...]
    steps: int
    """Steps in the plotted window."""
    window_s: tuple[float, float]
    render_s: float
    """Wall time spent reading, drawing and writing (s)."""
    panels: dict[str, Any] = field(default_factory=dict, repr=False)
    """Panel name -> the data it was drawn from (:mod:`amosctl.view.plots` dataclasses)."""

    def as_dict(self) -> dict[str, Any]:
        """The result as ``amosctl plot --json`` prints it."""
        return {
            "log": self.log,
            "out": self.out,
            "files": dict(self.files),
            "drawn": list(self.files),
            "skipped": dict(self.skipped),
            "notes": list(self.notes),
            "steps": self.steps,
            "window_s": [round(self.window_s[0], 4), round(self.window_s[1], 4)],
            "render_s": round(self.render_s, 3),
        }


def default_out(log: str | Path) -> Path:
    """``logs/run.mcap`` -> ``logs/run-plots`` (the folder the figures go into by default)."""
    p = Path(log)
    return p.with_name(p.name.removesuffix(".mcap") + "-plots")


def file_names(leg: str, fmt: str) -> dict[str, str]:
    """Panel name -> file name inside the output folder."""
    from amosctl.view.series import PANELS

    return {name: (f"joints-{leg}" if name == "joints" else name) + f".{fmt}" for name in PANELS}


def _check_request(req: PlotRequest) -> None:
    from amosctl.robot import LEG_NAMES

    if req.format not in IMAGE_FORMATS:
        raise ConfigError(f"unknown image format {req.format!r}", field="--format", allowed="png, svg")
    if req.leg not in LEG_NAMES:
        raise ConfigError(f"unknown leg {req.leg!r}", field="--leg", allowed=", ".join(LEG_NAMES))
    w, h = req.size_px
    if not (MIN_SIZE_PX[0] <= w <= MAX_SIZE_PX[0] and MIN_SIZE_PX[1] <= h <= MAX_SIZE_PX[1]):
        raise ConfigError(
            f"figure size {w}x{h} px is out of range",
            field="--size",
            allowed=f"{MIN_SIZE_PX[0]}..{MAX_SIZE_PX[0]} x {MIN_SIZE_PX[1]}..{MAX_SIZE_PX[1]}",
        )
    for name, value in (("--skip", req.skip_s), ("--until", req.until_s)):
        if value is not None and not (math.isfinite(value) and value >= 0.0):
            raise ConfigError(f"must be a non-negative number of seconds, got {value}", field=name)


def logged_controller(run: dict[str, str], log: Path) -> tuple[ControllerConfig, str | None]:
    """The controller configuration the log was recorded with, and a note when the defaults stand in
    (a log of another writer, or a profile this amosctl cannot read: a figure is still worth drawing)."""
    from amosctl.app.compose import profile_from_log
    from amosctl.runtime.controller.config import ControllerConfig

    if not run.get("profile_json"):
        return ControllerConfig(), "the log has no profile: default contact rule and S/E thresholds drawn"
    try:
        profile, _ = profile_from_log(run, str(log))
    except ConfigError as exc:
        return ControllerConfig(), f"the log's profile is unreadable ({exc.message}); defaults drawn"
    return profile.controller, None


def render(figure: Figure, fmt: str) -> bytes:
    """The figure as PNG or SVG bytes, stamped as an amosctl plot (what the output guard recognises)."""
    from amosctl import __version__
    from amosctl.outputs import PLOT_CREATOR
    from amosctl.view.plots import DPI

    stamp = f"{PLOT_CREATOR}{__version__} plot"
    metadata = {"Software": stamp} if fmt == "png" else {"Creator": stamp, "Date": None}
    buf = io.BytesIO()
    figure.savefig(buf, format=fmt, dpi=DPI, metadata=metadata)
    return buf.getvalue()


def plot(req: PlotRequest) -> PlotResult:
    """Draw the figures of the log ``req.log`` into ``req.out`` (see the module docstring).

    Raises ConfigError (exit 2) for a bad request or an output path the guard refuses, LogError (exit 1)
    for a log that cannot be read, AmosError (exit 1) for a log without steps or a file that cannot be
    written. A panel the log cannot feed is not an error: it is in ``skipped`` with the reason.
    """
    from amosctl.app.gait import contact_threshold
    from amosctl.outputs import PLOT_FOLDER, PLOT_IMAGE, check_output, check_outputs, write_output
    from amosctl.view import plots
    from amosctl.view.series import build_panels, read_series

    started = time.perf_counter()
    _check_request(req)
    log = Path(req.log)
    out = Path(req.out) if req.out is not None else default_out(log)
    check_output(out, PLOT_FOLDER, option="--out")
    names = file_names(req.leg, req.format)
    targets = {name: out / file for name, file in names.items()}
    check_outputs([(path, PLOT_IMAGE, "--out") for path in targets.values()], force=req.force, inputs=[log])
    series = read_series(log)
    config, note = logged_controller(series.run, log)
    panels = build_panels(
        series,
        leg=req.leg,
        contact=contact_threshold(config.preprocessing),
        searching_threshold=config.local_leg.searching_threshold,
        elevation_threshold=config.local_leg.elevation_threshold,
        skip_s=req.skip_s,
        until_s=req.until_s,
    )
    if note is not None:
        panels.notes.insert(0, note)
    draw = {
        "gait": plots.plot_gait,
        "mi_terrain": plots.plot_mi_terrain,
        "reflexes": plots.plot_reflexes,
        "joints": plots.plot_joints,
        "power": plots.plot_power,
        "path": plots.plot_path,
    }
    files: dict[str, str] = {}
    for name, data in panels.data.items():
        figure = draw[name](data, size_px=req.size_px)
        try:
            image = render(figure, req.format)
        except (OSError, ValueError, MemoryError) as exc:
            raise AmosError(f"{targets[name]}: cannot draw the {name} figure: {exc}") from None
        write_output(targets[name], image, PLOT_IMAGE, force=req.force, option="--out", others=[log])
        files[name] = str(targets[name])
    return PlotResult(
        log=str(log),
        out=str(out),
        files=files,
        skipped=dict(panels.skipped),
        notes=tuple(panels.notes),
        steps=panels.steps,
        window_s=panels.window_s,
        render_s=time.perf_counter() - started,
        panels=dict(panels.data),
    )
