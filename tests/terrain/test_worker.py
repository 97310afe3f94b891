"""The worker publishes labels off-thread, drops frames instead of blocking, and survives failures."""

from __future__ import annotations

import threading
import time

import numpy as np

from amosctl.robot import TERRAIN_CLASSES
from amosctl.terrain.worker import TerrainWorker

CLASSES = list(TERRAIN_CLASSES)


def test_worker_publishes_the_classifiers_label(trained, texture):
    clf, _ = trained
    img = texture("vegetated", 123)
    expected = clf.predict(img)
    with TerrainWorker(clf, rate_hz=100.0) as worker:
        assert worker.latest() is None
        assert worker.submit(img, 2.5)
        assert worker.wait_idle(10.0)
        label = worker.latest()
    assert label is not None
    assert (label.cls, label.t, label.confidence) == (expected.cls, 2.5, expected.confidence)
    assert label.scores == expected.scores
    assert label.latency_s > 0
    assert worker.error() is None


def test_worker_survives_failing_frames_and_recovers(trained, texture):
    clf, _ = trained
    with TerrainWorker(clf, rate_hz=100.0) as worker:
        worker.submit(texture("hard", 1), 0.0)
        worker.wait_idle(10.0)
        good = worker.latest()
        # real failures of the real classifier: not an image, a 5-channel array, an object array
        for k, bad in enumerate([np.zeros((0, 0), np.uint8), np.zeros((4, 4, 5)), np.array([object()])]):
            assert worker.submit(bad, 1.0 + k)
            assert worker.wait_idle(10.0)
            failure = worker.error()
            assert failure is not None and failure.consecutive == k + 1 and failure.t == 1.0 + k
            assert worker.latest() is good  # the last good label is kept
        assert "ValueError" in failure.message or "TypeError" in failure.message
        worker.submit(texture("rough", 2), 10.0)
        worker.wait_idle(10.0)
        assert worker.error() is None
        assert worker.latest().t == 10.0
        stats = worker.stats()
    assert (stats.classified, stats.failed) == (2, 3)


class _Gate:
    """A predictor that holds each frame until released, to make "busy" observable deterministically."""

    def __init__(self, clf) -> None:
        self.clf = clf
        self.entered = threading.Event()
        self.release = threading.Event()

    def predict(self, image):
        self.entered.set()
        self.release.wait(10.0)
        return self.clf.predict(image)


def test_submit_drops_when_busy_and_does_not_block(trained):
    clf, _ = trained
    gate = _Gate(clf)
    img = np.zeros((120, 160), np.uint8)
    with TerrainWorker(gate, rate_hz=1000.0) as worker:
        assert worker.submit(img, 0.0)
        assert gate.entered.wait(10.0)
        t0 = time.perf_counter()
        taken = [worker.submit(img, 0.1 * k) for k in range(1, 21)]
        elapsed = time.perf_counter() - t0
        assert not any(taken)
        assert elapsed < 1.0  # the classifier holds for up to 10 s; submit must not wait for it
        gate.release.set()
        assert worker.wait_idle(10.0)
        stats = worker.stats()
    assert (stats.accepted, stats.dropped_busy) == (1, 20)


def test_rate_limit_uses_frame_time(trained):
    clf, _ = trained
    img = np.zeros((120, 160), np.uint8)
    with TerrainWorker(clf, rate_hz=5.0) as worker:  # at most one frame per 0.2 s of frame time
        accepted = []
        for k in range(27):  # one second of frames at 27 Hz
            t = k / 27
            worker.wait_idle(10.0)
            if worker.submit(img, t):
                accepted.append(t)
        stats = worker.stats()
    gaps = np.diff(accepted)
    assert len(accepted) == 5
    assert np.all(gaps >= 0.2 - 1e-9)
    assert stats.dropped_rate == 27 - 5


def test_stop_is_prompt_and_repeatable(trained):
    clf, _ = trained
    worker = TerrainWorker(clf, rate_hz=5.0).start()
    worker.stop()
    worker.stop()
    assert not worker.submit(np.zeros((2, 2), np.uint8), 0.0)  # a stopped worker takes nothing
