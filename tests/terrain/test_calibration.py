"""The classifier's confidence is a calibrated probability and it says when an image is unlike its training
set; a low-confidence label does not change the gait and the smoother says why."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from amosctl.paths import resolve
from amosctl.robot import TERRAIN_CLASSES
from amosctl.terrain.classifier import TerrainClassifier, fit_temperature, softmax
from amosctl.terrain.config import RuntimeConfig
from amosctl.terrain.model_io import MODEL_SUFFIX, build_manifest, load_classifier, manifest_path, save
from amosctl.terrain.smoothing import TerrainSmoother
from amosctl.terrain.worker import TerrainLabel

CLASSES = list(TERRAIN_CLASSES)


@pytest.mark.slow  # trains a small classifier first
def test_confidence_is_not_one_on_every_image(trained, texture):
    """The old margin confidence clipped every score gap of one vote or more to 1.00."""
    clf, report = trained
    preds = [clf.predict(texture(c, 70_000 + k)) for c in CLASSES for k in range(3)]
    for pred in preds:
        assert sum(pred.probabilities.values()) == pytest.approx(1.0)
        assert pred.confidence == pytest.approx(max(pred.probabilities.values()))
        assert pred.probabilities[pred.cls] == pred.confidence and pred.calibrated
    assert min(p.confidence for p in preds) < 0.99
    assert report.temperature is not None and report.temperature > 0


def test_noise_is_out_of_distribution(trained, texture):
    clf, _ = trained
    noise = np.random.default_rng(5).integers(0, 256, (120, 160, 3), np.uint8)
    fresh = [clf.predict(texture(c, 80_000 + k)).ood_score for c in CLASSES for k in range(3)]
    assert np.median(fresh) <= 1.5
    assert clf.predict(noise).ood_score > 1.5 * max(fresh)


def test_the_temperature_is_the_likelihood_optimum() -> None:
    rng = np.random.default_rng(0)
    y = rng.integers(0, 3, 400)
    scores = rng.normal(0, 1, (400, 3))
    scores[np.arange(400), y] += 1.5
    t = fit_temperature(scores, y)

    def nll(temp: float) -> float:
        return float(-np.log(softmax(scores, temp)[np.arange(400), y]).mean())

    assert nll(t) <= min(nll(t * 0.8), nll(t * 1.25))


def test_a_saved_model_keeps_its_calibration(trained, tmp_path: Path) -> None:
    clf, report = trained
    manifest = build_manifest(
        clf, training_accuracy=report.training_accuracy, cv_accuracy=report.cv_accuracy, cv_folds=3,
        images_per_class=report.images_per_class, data_hash="0" * 64,
    )  # fmt: skip
    save(clf, manifest, tmp_path / "m.skops")
    loaded, _ = load_classifier(tmp_path / "m.skops")
    assert loaded.calibration.temperature == pytest.approx(clf.calibration.temperature)
    assert loaded.calibration.ood_basis == "training images"
    np.testing.assert_allclose(loaded.calibration.centroids, clf.calibration.centroids)


def test_a_model_saved_before_calibration_still_loads_and_says_so(tmp_path: Path) -> None:
    """The shipped model, or any model without a calibration record: T = 1, centroids from the support
    vectors, ``calibrated`` False; its self-test still passes."""
    shipped = resolve("models", "terrain", suffix=MODEL_SUFFIX)
    data = json.loads(manifest_path(shipped).read_text())
    if data.get("calibration") is not None:  # a re-trained shipped model: strip the record to check
        shutil.copy(shipped, tmp_path / "old.skops")
        shipped = tmp_path / "old.skops"
        manifest_path(shipped).write_text(json.dumps({**data, "calibration": None}), encoding="utf-8")
    clf, _ = load_classifier(shipped)
    assert isinstance(clf, TerrainClassifier) and clf.calibration.temperature is None
    assert clf.calibration.ood_basis == "support vectors"
    pred = clf.predict(np.random.default_rng(5).integers(0, 256, (120, 160, 3), np.uint8))
    assert not pred.calibrated and 0 < pred.confidence < 1 and pred.ood_score > 0


def _label(cls: str, confidence: float, t: float, ood: float | None = None) -> TerrainLabel:
    return TerrainLabel(cls, confidence, t, {}, 0.0, ood_score=ood)


def test_a_low_confidence_label_keeps_the_gait_and_says_why() -> None:
    smoother = TerrainSmoother(RuntimeConfig(window=1, agreement=1, min_confidence=0.6), initial="hard")
    decision = smoother.update(_label("rough", 0.45, 1.0), 1.0)
    assert decision.cls == "hard" and decision.reason.startswith("low-confidence: rough at 0.45 < 0.6")
    assert smoother.update(_label("rough", 0.7, 1.2), 1.2).cls == "rough"


def test_an_out_of_distribution_label_keeps_the_gait() -> None:
    smoother = TerrainSmoother(RuntimeConfig(window=1, agreement=1, max_ood_score=3.0), initial="hard")
    decision = smoother.update(_label("rough", 0.9, 1.0, ood=7.5), 1.0)
    assert decision.cls == "hard" and decision.reason.startswith("out-of-distribution: rough")


def test_the_label_event_carries_the_reason() -> None:
    from amosctl.runtime.terrain_events import TerrainEvents
    from amosctl.terrain.online import TerrainMonitor

    class Fixed:
        def predict(self, image: np.ndarray) -> object:
            from amosctl.terrain.classifier import TerrainPrediction

            return TerrainPrediction("rough", {}, 0.3, 10, {"rough": 0.3}, True, 0.8)

    from amosctl.robot import CameraFrame
    from amosctl.terrain.config import TerrainConfig

    config = TerrainConfig(runtime=RuntimeConfig(window=1, agreement=1, min_confidence=0.5))
    events: list[tuple[str, dict]] = []
    with TerrainMonitor(Fixed(), config, initial="hard", inline=True) as monitor:
        sink = TerrainEvents(monitor, lambda t, kind, data: events.append((kind, data)))
        frame = CameraFrame(np.zeros((4, 4, 3), np.uint8), 0.5)
        assert sink.update(1, 0.5, frame) == "hard"
    label = next(data for kind, data in events if kind == "terrain_label")
    assert label["reason"].startswith("low-confidence") and label["ood_score"] == 0.8
