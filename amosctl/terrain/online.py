"""The terrain classifier as the control loop holds it: worker thread + smoother behind two calls.

:class:`TerrainMonitor` matches the runtime's ``TerrainSource`` protocol: ``submit(frame)`` hands a
:class:`~amosctl.robot.CameraFrame` to the worker (never blocks, may drop it) and ``label()`` returns the
smoothed, stable class (or None before one is established). The current time for the staleness check is
the newest frame time seen, i.e. body time, unless the caller passes ``now``. :meth:`status` gives what
a log line needs: the stable class, the reason, the newest raw label with its confidence, the failure.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from amosctl.robot import CameraFrame
from amosctl.terrain.config import TerrainConfig
from amosctl.terrain.smoothing import TerrainDecision, TerrainSmoother
from amosctl.terrain.worker import Predictor, TerrainFailure, TerrainLabel, TerrainWorker


@dataclass(frozen=True, slots=True)
class TerrainStatus:
    decision: TerrainDecision
    label: TerrainLabel | None
    """The newest raw (unsmoothed) label."""
    failure: TerrainFailure | None


class TerrainMonitor:
    """Worker + smoother; call :meth:`close` (or use ``with``) to stop the thread."""

    def __init__(
        self, predictor: Predictor, config: TerrainConfig, initial: str | None = None, *, inline: bool = False
    ) -> None:
        self.config = config
        self._worker = TerrainWorker(predictor, config.runtime.rate_hz, inline=inline).start()
        self._smoother = TerrainSmoother(config.runtime, initial)
        self._now: float | None = None
        self._decision = TerrainDecision(initial, "waiting: no terrain label yet")

    @classmethod
    def from_config(
        cls, config: TerrainConfig, initial: str | None = None, *, inline: bool = False
    ) -> TerrainMonitor:
        """Load ``config.model`` (a shipped name or a path; refused unless safe, see model_io) and start.

        ``inline``: classify in the caller's thread, in body time (see :mod:`amosctl.terrain.worker`).

        Raises AmosError when the model is missing, unsafe or trained for other classes.
        """
        from amosctl.errors import AmosError
        from amosctl.paths import resolve
        from amosctl.terrain.model_io import MODEL_SUFFIX, load_classifier

        path: Path = resolve("models", config.model, suffix=MODEL_SUFFIX)
        classifier, manifest = load_classifier(path)
        if manifest.classes != list(config.classes):
            raise AmosError(
                f"{path}: the model knows the classes {manifest.classes}, the configuration expects "
                f"{list(config.classes)}"
            )
        return cls(classifier, config, initial, inline=inline)

    def submit(self, frame: CameraFrame) -> None:
        """Offer a camera frame (non-blocking; dropped while the worker is busy or above its rate)."""
        self._now = frame.t if self._now is None else max(self._now, frame.t)
        self._worker.submit(frame.pixels, frame.t)

    def label(self, now: float | None = None) -> str | None:
        """The smoothed terrain class at ``now`` (default: the newest frame time seen)."""
        t = now if now is not None else self._now
        latest = self._worker.latest()
        failure = self._worker.error()
        if t is None:
            t = latest.t if latest is not None else 0.0
        self._decision = self._smoother.update(latest, t, failure.message if failure else None)
        return self._decision.cls

    def raw_label(self) -> tuple[str, float, float] | None:
        """The newest unsmoothed label as (class, confidence, frame time), for the log."""
        latest = self._worker.latest()
        return None if latest is None else (latest.cls, latest.confidence, latest.t)

    def failure(self) -> TerrainFailure | None:
        """The last classification failure if the newest attempt failed (for the log), else None."""
        return self._worker.error()

    def status(self) -> TerrainStatus:
        """The last decision of :meth:`label` and the newest raw label and failure."""
        return TerrainStatus(self._decision, self._worker.latest(), self._worker.error())

    def wait_idle(self, timeout_s: float) -> bool:
        """Block until the worker is idle (tools and tests only, never the control loop)."""
        return self._worker.wait_idle(timeout_s)

    def close(self) -> None:
        self._worker.stop()

    def __enter__(self) -> TerrainMonitor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
