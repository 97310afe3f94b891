"""Hostile terrain models: arrays too large to allocate are refused from their .npy headers, a model that
does not prove it works (NaN, zero scale, foreign classes, a failing self-test) is refused on load, and
a classifier that fails inside a run is logged as ``terrain_error`` with the gait held
(docs/limits.md#model-files)."""

from __future__ import annotations

import json
import subprocess
import sys
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import skops.io as sio
from cli_helpers import run_amosctl

from amosctl.errors import AmosError
from amosctl.limits import MAX_MODEL_ARRAY_BYTES
from amosctl.paths import resolve
from amosctl.robot import CameraFrame
from amosctl.runtime.terrain_events import TerrainEvents
from amosctl.terrain import model_io
from amosctl.terrain.classifier import TerrainPrediction
from amosctl.terrain.config import TerrainConfig
from amosctl.terrain.online import TerrainMonitor

SHIPPED = resolve("models", "terrain", suffix=model_io.MODEL_SUFFIX)


def _shipped_bundle() -> tuple[dict[str, Any], model_io.ModelManifest]:
    return sio.load(SHIPPED), model_io.read_manifest(SHIPPED)


def write_model(path: Path, bundle: dict[str, Any], manifest: model_io.ModelManifest, deflate: bool = False):
    """Write ``bundle`` as a model file with a side-car manifest whose SHA-256 matches, as save() does but
    without its checks (a hostile file is one save() would not have written)."""
    embedded = manifest.model_copy(update={"model_sha256": ""})
    sio.dump({**bundle, "manifest": embedded.model_dump(mode="json")}, path,
             compression=zipfile.ZIP_DEFLATED if deflate else zipfile.ZIP_STORED)  # fmt: skip
    side = manifest.model_copy(update={"model_sha256": model_io.file_sha256(path)})
    model_io.manifest_path(path).write_text(json.dumps(side.model_dump(mode="json")), encoding="utf-8")
    return path


def _tampered(tmp_path: Path, change: Any, name: str = "bad.skops") -> Path:
    bundle, manifest = _shipped_bundle()
    manifest = change(bundle, manifest) or manifest
    return write_model(tmp_path / name, bundle, manifest)


def _svc(bundle: dict[str, Any]) -> Any:
    return bundle["svm"].steps[1][1]


def _scaler(bundle: dict[str, Any]) -> Any:
    return bundle["svm"].steps[0][1]


def test_shipped_model_passes_its_self_test() -> None:
    classifier, manifest = model_io.load_classifier(SHIPPED)
    assert manifest.self_test is not None
    n_features = model_io.feature_length(manifest.vocabulary_size, classifier.feature_config)
    assert len(manifest.self_test.vector) == n_features


@pytest.mark.slow
def test_nan_intercepts_refused_and_never_printed_as_json(tmp_path: Path) -> None:
    def nan_intercepts(bundle: dict[str, Any], _: model_io.ModelManifest) -> None:
        svc = _svc(bundle)
        svc._intercept_ = np.full_like(svc._intercept_, np.nan)
        svc.intercept_ = np.full_like(svc.intercept_, np.nan)

    model = _tampered(tmp_path, nan_intercepts)
    image = tmp_path / "frame.png"
    import cv2

    cv2.imwrite(str(image), np.random.default_rng(0).integers(0, 255, (120, 160, 3), np.uint8))
    proc = run_amosctl("classify-terrain", str(image), "--model", str(model), "--json", flat_stderr=True)
    assert proc.returncode != 0 and "NaN" not in proc.stdout
    assert "intercept is not finite" in proc.stderr and "Traceback" not in proc.stderr


def test_nan_model_does_not_start_an_auto_gait_run(tmp_path: Path) -> None:
    def nan_intercepts(bundle: dict[str, Any], _: model_io.ModelManifest) -> None:
        _svc(bundle)._intercept_[:] = np.nan

    model = _tampered(tmp_path, nan_intercepts)
    with pytest.raises(AmosError, match="not finite"):
        TerrainMonitor.from_config(TerrainConfig(model=str(model)), inline=True)


def test_zero_scale_refused(tmp_path: Path) -> None:
    def zero_scale(bundle: dict[str, Any], _: model_io.ModelManifest) -> None:
        _scaler(bundle).scale_[3] = 0.0

    with pytest.raises(AmosError, match="zero or negative scale"):
        model_io.load_classifier(_tampered(tmp_path, zero_scale))


def test_changed_parameter_fails_the_self_test(tmp_path: Path) -> None:
    def shift(bundle: dict[str, Any], _: model_io.ModelManifest) -> None:
        _svc(bundle)._intercept_ += 0.25

    with pytest.raises(AmosError, match="self-test gives other scores"):
        model_io.load_classifier(_tampered(tmp_path, shift))


def test_model_without_self_test_refused(tmp_path: Path) -> None:
    model = _tampered(tmp_path, lambda b, m: m.model_copy(update={"self_test": None}))
    with pytest.raises(AmosError, match="no self_test reference"):
        model_io.load_classifier(model)


def test_foreign_classes_refused(tmp_path: Path) -> None:
    def rename(bundle: dict[str, Any], manifest: model_io.ModelManifest) -> model_io.ModelManifest:
        bundle["classes"] = ["hard", "loose", "rough", "lava"]
        per = dict(zip(bundle["classes"], manifest.images_per_class.values(), strict=True))
        return manifest.model_copy(update={"classes": bundle["classes"], "images_per_class": per})

    with pytest.raises(AmosError, match="must be distinct terrain classes"):
        model_io.load_classifier(_tampered(tmp_path, rename))


_LOAD_PEAK = """
import sys, time


def peak_kb():
    # VmHWM, this program's own peak (ru_maxrss carries a large parent's peak across exec)
    for line in open("/proc/self/status"):
        if line.startswith("VmHWM:"):
            return int(line.split()[1])


from amosctl.terrain import model_io
before = peak_kb()
t = time.monotonic()
try:
    model_io.load_classifier(sys.argv[1])
    print("loaded")
except Exception as exc:
    print("refused", type(exc).__name__, exc)
after = peak_kb()
print(time.monotonic() - t, after - before)
"""


@pytest.mark.slow
def test_oversized_vocabulary_refused_from_its_header(tmp_path: Path) -> None:
    bundle, manifest = _shipped_bundle()
    words = 3 * MAX_MODEL_ARRAY_BYTES // (128 * 4)  # 192 MB of float32, in a few hundred KB of deflate
    bundle["centres"] = np.zeros((words, 128), np.float32)
    big = manifest.model_copy(update={"vocabulary_size": words})
    model = write_model(tmp_path / "big.skops", bundle, big, deflate=True)
    del bundle
    assert model.stat().st_size < 2_000_000
    out = subprocess.run([sys.executable, "-c", _LOAD_PEAK, str(model)], capture_output=True, text=True,
                         timeout=120, check=True).stdout.splitlines()  # fmt: skip
    assert out[0].startswith("refused AmosError") and "over the" in out[0] and "byte cap" in out[0], out
    seconds, grown_kb = map(float, out[1].split())
    assert seconds < 2.0
    assert grown_kb < 64_000  # loading it would take 192 MB, twice


class _Flaky:
    """A predictor that classifies its first frame and fails on the others (a broken model at run time)."""

    def __init__(self) -> None:
        self.calls = 0

    def predict(self, image: np.ndarray) -> TerrainPrediction:
        self.calls += 1
        if self.calls > 1:
            raise ValueError("the classifier gave non-finite scores [nan, nan, nan, nan]")
        scores = {"hard": 0.0, "loose": 0.0, "rough": 3.0, "vegetated": 0.0}
        return TerrainPrediction("rough", scores, 1.0, 50)


def test_classifier_failing_in_a_run_is_an_event_and_the_gait_holds() -> None:
    cfg = TerrainConfig()
    events: list[tuple[float, str, dict[str, Any]]] = []
    pixels = np.zeros((120, 160, 3), np.uint8)
    with TerrainMonitor(_Flaky(), cfg, initial="rough", inline=True) as monitor:
        feed = TerrainEvents(monitor, lambda t, kind, data: events.append((t, kind, data)))
        labels = [feed.update(step, step * 0.5, CameraFrame(pixels, step * 0.5)) for step in range(6)]
    errors = [d for _, k, d in events if k == "terrain_error"]
    assert errors, events
    assert "non-finite scores" in errors[0]["message"]
    assert [e["consecutive"] for e in errors] == list(range(1, len(errors) + 1))
    assert set(labels) == {"rough"}  # the gait's class stays where it was


def test_non_finite_scores_raise_inside_predict() -> None:
    classifier, _ = model_io.load_classifier(SHIPPED)
    classifier.svm.steps[1][1]._intercept_[:] = np.nan
    with pytest.raises(ValueError, match="non-finite scores"):
        classifier.predict(np.zeros((120, 160, 3), np.uint8))
