"""The terrain classifier as the loop sees it: frames in, a gait-choosing label out, and the log events
that let a reader follow both.

The classifier runs off the loop (:mod:`amosctl.terrain`); the loop only submits camera frames and asks
for labels, so a slow classification never delays a step. Two event kinds go to the log:

- ``terrain_label``: one per classified frame (class, confidence, frame time, and the stable label then;
  from a :class:`StatusSource` also the out-of-distribution score and the smoother's reason, which says
  why a low-confidence label did not change the gait);
- ``terrain``: when the smoothed label that chooses the gait changes (``from`` -> ``to``);
- ``terrain_error``: one per frame the classifier failed on (the message, the frame time and how many
  failed in a row); the stable label, and so the gait, stays what it was.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol, runtime_checkable

EventSink = Callable[[float, str, dict[str, Any]], None]
"""Writes one log event: (log time in s, kind, data)."""


class TerrainSource(Protocol):
    """A terrain classifier running off the loop: fed camera frames, asked for its current label."""

    def submit(self, frame: Any) -> None: ...

    def label(self) -> str | None:
        """The smoothed class that chooses the gait (None until one is established)."""
        ...

    def raw_label(self) -> tuple[str, float, float] | None:
        """The newest unsmoothed classification: (class, confidence in [0, 1], frame time in s)."""
        ...


@runtime_checkable
class FailureSource(Protocol):
    """A :class:`TerrainSource` that also reports its last failure (``TerrainMonitor`` does)."""

    def failure(self) -> Any:
        """The last failure (with ``message``, ``t``, ``consecutive``) if the newest attempt failed."""
        ...


@runtime_checkable
class StatusSource(Protocol):
    """A :class:`TerrainSource` that also tells why it holds its label (``TerrainMonitor`` does)."""

    def status(self) -> Any:
        """The last decision (``decision.reason``) and the newest raw label (``label.ood_score``)."""
        ...


class TerrainEvents:
    """Feeds a :class:`TerrainSource` each step and logs what it classified and when the label changed."""

    def __init__(self, source: TerrainSource, event: EventSink) -> None:
        self._source = source
        self._event = event
        self._label: str | None = None
        self._raw_t: float | None = None
        self._failure: Any = None

    def update(self, step: int, t_log: float, camera: Any | None) -> str | None:
        """Submit this step's frame (if any); return the stable label that chooses the gait."""
        if camera is not None:
            self._source.submit(camera)
        label = self._source.label()
        raw = self._source.raw_label()
        if raw is not None and raw[2] != self._raw_t:  # one event per classified frame
            self._raw_t = raw[2]
            data = {"step": step, "class": raw[0], "confidence": raw[1], "frame_t": raw[2], "stable": label}
            if isinstance(self._source, StatusSource):
                status = self._source.status()
                data["ood_score"] = getattr(status.label, "ood_score", None)
                data["reason"] = status.decision.reason
            self._event(t_log, "terrain_label", data)
        failure = self._source.failure() if isinstance(self._source, FailureSource) else None
        if failure is not None and failure != self._failure:  # one event per failed frame
            data = {"step": step, "message": failure.message, "frame_t": failure.t}
            self._event(t_log, "terrain_error", {**data, "consecutive": failure.consecutive, "stable": label})
        self._failure = failure
        if label != self._label:
            self._event(t_log, "terrain", {"step": step, "from": self._label, "to": label})
            self._label = label
        return label
