"""The classifier off the control loop: one worker thread, one frame slot, the latest label.

The 27 Hz loop calls :meth:`TerrainWorker.submit` with each camera frame; the call never blocks: a frame
is dropped when the worker is still busy with the previous one or when it comes sooner than the
configured rate allows (timed by the frame's own timestamp, so a simulation is deterministic in which
frames are taken). :meth:`TerrainWorker.latest` returns the newest label without waiting. An exception in
the classifier is caught, counted and exposed through :meth:`TerrainWorker.error`; it never reaches the
loop, and the worker goes on with the next frame.

One thread and one BLAS/OpenCV thread: SIFT and the SVM are small enough that more threads only add
jitter on a 2-core machine (docs/terrain.md#single-thread-worker).

``inline=True`` is for a body that runs in its own time (the simulator as fast as possible, a replay):
there the loop waits for the body anyway, so :meth:`TerrainWorker.submit` classifies the accepted frame
at once in the caller's thread. The same frames are taken (by the same rate rule on frame time) and the
label is available at the frame's own step, so a simulated run with ``--gait auto`` is deterministic and
not tied to wall time. On hardware (wall time) the worker thread keeps the classifier off the loop.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from amosctl.terrain.classifier import TerrainPrediction


class Predictor(Protocol):
    def predict(self, image: np.ndarray) -> TerrainPrediction: ...


@dataclass(frozen=True, slots=True)
class TerrainLabel:
    """The newest classification, as the loop sees it."""

    cls: str
    confidence: float
    t: float
    """Capture time of the classified frame (the frame's clock, s)."""
    scores: dict[str, float]
    latency_s: float
    """Wall time the classification took (s)."""
    ood_score: float | None = None
    """How unlike the training images the frame is (see :mod:`amosctl.terrain.classifier`)."""
    calibrated: bool = False
    """Whether ``confidence`` is a calibrated probability (the model has a fitted temperature)."""


@dataclass(frozen=True, slots=True)
class TerrainFailure:
    """The last classification that raised."""

    message: str
    t: float
    """Capture time of the frame that failed (s)."""
    consecutive: int
    """Failures in a row since the last success."""


@dataclass(frozen=True, slots=True)
class WorkerStats:
    submitted: int
    accepted: int
    dropped_busy: int
    dropped_rate: int
    classified: int
    failed: int


class TerrainWorker:
    """Runs ``predictor.predict`` on submitted frames in a daemon thread. Use as a context manager or
    call :meth:`start` / :meth:`stop`."""

    def __init__(self, predictor: Predictor, rate_hz: float, *, inline: bool = False) -> None:
        if not rate_hz > 0:
            raise ValueError("rate_hz must be > 0")
        self._predictor = predictor
        self._inline = inline
        self._limiter: object | None = None
        self._min_interval = 1.0 / rate_hz
        self._cond = threading.Condition()
        self._pending: tuple[np.ndarray, float] | None = None
        self._busy = False
        self._stopping = False
        self._thread: threading.Thread | None = None
        self._latest: TerrainLabel | None = None
        self._failure: TerrainFailure | None = None
        self._last_accepted_t: float | None = None
        self._counts = dict.fromkeys(
            ("submitted", "accepted", "dropped_busy", "dropped_rate", "classified", "failed"), 0
        )

    def start(self) -> TerrainWorker:
        if self._inline:
            if self._limiter is None:
                from threadpoolctl import threadpool_limits

                self._limiter = threadpool_limits(limits=1)
            self._stopping = False
            return self
        with self._cond:
            if self._thread is not None:
                return self
            self._stopping = False
            self._thread = threading.Thread(target=self._run, name="amosctl-terrain", daemon=True)
            self._thread.start()
        return self

    def stop(self, timeout_s: float = 2.0) -> None:
        """Ask the thread to end after its current frame and wait up to ``timeout_s``."""
        if self._limiter is not None:
            self._limiter.restore_original_limits()  # type: ignore[attr-defined]
            self._limiter = None
        with self._cond:
            self._stopping = True
            self._cond.notify_all()
            thread = self._thread
        if thread is not None:
            thread.join(timeout_s)
        with self._cond:
            self._thread = None

    def __enter__(self) -> TerrainWorker:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def submit(self, frame: np.ndarray, t: float) -> bool:
        """Offer a frame captured at ``t``; True when it was taken, False when dropped. Never blocks
        on the classifier (it only takes a lock held for a few microseconds) and never raises."""
        with self._cond:
            self._counts["submitted"] += 1
            running = self._limiter is not None if self._inline else self._thread is not None
            if self._busy or not running or self._stopping:
                self._counts["dropped_busy"] += 1
                return False
            since = None if self._last_accepted_t is None else t - self._last_accepted_t
            if since is not None and 0.0 <= since < self._min_interval:  # a clock that went back resets
                self._counts["dropped_rate"] += 1
                return False
            try:
                # the thread reads it later and the driver may reuse its buffer; inline reads it now
                copy = np.asarray(frame) if self._inline else np.array(frame, copy=True)
            except Exception:  # noqa: BLE001 - an unconvertible frame: the worker reports it like any failure
                copy = np.zeros((0,), np.uint8)
            self._busy = True
            self._last_accepted_t = float(t)
            self._counts["accepted"] += 1
            if not self._inline:
                self._pending = (copy, float(t))
                self._cond.notify_all()
                return True
        self._classify(copy, float(t))
        return True

    def latest(self) -> TerrainLabel | None:
        """The newest successful label, or None before the first."""
        with self._cond:
            return self._latest

    def error(self) -> TerrainFailure | None:
        """The last failure if the newest attempt failed, else None."""
        with self._cond:
            return self._failure

    def idle(self) -> bool:
        """True when no frame is pending or being classified."""
        with self._cond:
            return not self._busy

    def wait_idle(self, timeout_s: float) -> bool:
        """Block until idle (for tools and tests, never the control loop); False on timeout."""
        deadline = time.monotonic() + timeout_s
        with self._cond:
            while self._busy:
                left = deadline - time.monotonic()
                if left <= 0:
                    return False
                self._cond.wait(left)
            return True

    def stats(self) -> WorkerStats:
        with self._cond:
            return WorkerStats(**self._counts)

    def _run(self) -> None:
        from threadpoolctl import threadpool_limits

        # BLAS at one thread while the worker runs: set once (a per-frame context costs ~0.7 ms here).
        # It is process-wide; the controller's small numpy operations do not gain from threads either.
        limiter = threadpool_limits(limits=1)
        try:
            self._serve()
        finally:
            limiter.restore_original_limits()

    def _serve(self) -> None:
        while True:
            with self._cond:
                while self._pending is None and not self._stopping:
                    self._cond.wait()
                if self._stopping:
                    self._busy = False
                    self._pending = None
                    self._cond.notify_all()
                    return
                frame, t = self._pending  # type: ignore[misc]
                self._pending = None
            self._classify(frame, t)

    def _classify(self, frame: np.ndarray, t: float) -> None:
        """Classify one accepted frame and publish the label or the failure (clears ``busy``)."""
        start = time.perf_counter()
        label: TerrainLabel | None = None
        message = ""
        try:
            pred = self._predictor.predict(frame)
            label = TerrainLabel(
                pred.cls, pred.confidence, t, dict(pred.scores), time.perf_counter() - start,
                ood_score=getattr(pred, "ood_score", None), calibrated=getattr(pred, "calibrated", False),
            )  # fmt: skip
        except Exception as exc:  # noqa: BLE001 - the loop must never see a classifier exception
            message = f"{type(exc).__name__}: {exc}"
        with self._cond:
            if label is not None:
                self._latest = label
                self._failure = None
                self._counts["classified"] += 1
            else:
                n = self._failure.consecutive + 1 if self._failure else 1
                self._failure = TerrainFailure(message, t, n)
                self._counts["failed"] += 1
            self._busy = False
            self._cond.notify_all()
