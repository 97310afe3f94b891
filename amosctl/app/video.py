"""Use case: an MP4 of a logged walk (``amosctl video``, ``amosctl run --video``).

The drawing is :mod:`amosctl.view.video` (the log's scene and link poses on a MuJoCo model, a camera that
follows the trunk); this module turns a request into that call and its result.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from amosctl.errors import AmosError
from amosctl.view.video import VideoOptions, VideoResult, render_log_video


@dataclass(slots=True)
class VideoRequest:
    """The ``amosctl video`` options, as data."""

    log: str
    out: str
    width: int = 640
    height: int = 480
    fps: float | None = None
    """None: one frame per logged link pose (real time)."""
    distance_m: float = 1.4
    overlay: bool = True
    force: bool = False
    """Replace ``out`` even when it is not a video amosctl wrote."""

    def options(self) -> VideoOptions:
        return VideoOptions(
            width=self.width, height=self.height, fps=self.fps, distance_m=self.distance_m,
            overlay=self.overlay,
        )  # fmt: skip


def video(request: VideoRequest) -> VideoResult:
    """Render ``request.log`` into ``request.out``. Raises ConfigError (exit 2) for a log without body
    geometry (an MBoard run, a format 1 log) or options out of range; AmosError when writing fails."""
    return render_log_video(request.log, request.out, request.options(), force=request.force)


def video_after_run(log: Path, out: str, *, force: bool) -> tuple[Path | None, AmosError | None]:
    """``run --video``: the video of the run just logged, or why there is none (the run itself stands)."""
    try:
        result = render_log_video(log, out, VideoOptions(), force=force, option="--video")
    except AmosError as exc:
        return None, AmosError(f"--video: {exc.message}")
    return result.path, None
