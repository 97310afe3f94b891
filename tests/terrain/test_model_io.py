"""Models survive a save/load round trip exactly; anything else is refused and never executed."""

from __future__ import annotations

import json
import pickle
import zipfile
from pathlib import Path

import numpy as np
import pytest
import skops.io as sio

from amosctl.errors import AmosError
from amosctl.robot import TERRAIN_CLASSES
from amosctl.terrain import model_io

CLASSES = list(TERRAIN_CLASSES)


def _save(trained, folder: Path) -> Path:
    clf, report = trained
    manifest = model_io.build_manifest(
        clf,
        training_accuracy=report.training_accuracy,
        cv_accuracy=report.cv_accuracy,
        cv_folds=3,
        images_per_class=report.images_per_class,
        data_hash="0" * 64,
    )
    path = folder / "terrain.skops"
    model_io.save(clf, manifest, path)
    return path


def _reseal(path: Path) -> None:
    """Make the side-car manifest's hash match the (crafted) file, so only the content checks remain."""
    mpath = model_io.manifest_path(path)
    data = json.loads(mpath.read_text())
    data["model_sha256"] = model_io.file_sha256(path)
    mpath.write_text(json.dumps(data))


def test_round_trip_predictions_are_identical(trained, texture, tmp_path):
    clf, report = trained
    path = _save(trained, tmp_path)
    loaded, manifest = model_io.load_classifier(path)
    assert manifest.classes == CLASSES
    assert manifest.vocabulary_size == clf.vocabulary_size == 40
    assert manifest.image_size == (160, 120)
    assert manifest.cv_accuracy == report.cv_accuracy
    assert manifest.model_sha256 == model_io.file_sha256(path)
    images = [texture(c, 70_000 + k) for c in CLASSES for k in range(3)] + [np.zeros((1, 1), np.uint8)]
    for img in images:
        a, b = clf.predict(img), loaded.predict(img)
        assert a.cls == b.cls
        assert a.scores == b.scores  # bit-identical floats
        assert a.confidence == b.confidence
    assert sio.get_untrusted_types(file=path) == []


def test_manifest_names_the_model_and_versions(trained, tmp_path):
    path = _save(trained, tmp_path)
    data = json.loads((tmp_path / "terrain.manifest.json").read_text())
    for key in (
        "classes",
        "vocabulary_size",
        "image_size",
        "training_accuracy",
        "data_hash",
        "amosctl_version",
    ):
        assert key in data
    assert data["format"] == model_io.MODEL_FORMAT
    assert path.exists()


def _crafted_system_payload(path: Path, marker: Path) -> None:
    """A skops archive whose schema builds ``posix.system("touch marker")``
    (docs/terrain.md#safe-model-persistence)."""
    sio.dump({"a": (f"touch {marker}",)}, path)
    with zipfile.ZipFile(path) as z:
        schema = json.loads(z.read("schema.json"))
        others = {n: z.read(n) for n in z.namelist() if n != "schema.json"}
    args = schema["content"]["a"]
    schema["content"]["a"] = {
        "__class__": "system",
        "__module__": "posix",
        "__loader__": "ConstructorFromReduceNode",
        "content": args,
        "__id__": 1,
    }
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("schema.json", json.dumps(schema))
        for n, b in others.items():
            z.writestr(n, b)


def test_skops_file_with_os_system_is_refused_and_not_run(trained, tmp_path):
    path = _save(trained, tmp_path)
    marker = tmp_path / "pwned"
    _crafted_system_payload(path, marker)
    _reseal(path)
    assert "posix.system" in sio.get_untrusted_types(file=path)  # the file really is hostile
    with pytest.raises(AmosError, match="posix.system"):
        model_io.load_classifier(path)
    assert not marker.exists()


class _Payload:
    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        import os

        return (os.system, (f"touch {self.marker}",))


def test_pickle_model_file_is_refused_and_not_run(trained, tmp_path):
    path = _save(trained, tmp_path)
    marker = tmp_path / "pwned"
    path.write_bytes(pickle.dumps({"svm": _Payload(marker)}))  # what joblib.dump writes, in essence
    _reseal(path)
    with pytest.raises(AmosError, match="not a skops archive"):
        model_io.load_classifier(path)
    assert not marker.exists()


def test_changed_model_file_is_refused(trained, tmp_path):
    path = _save(trained, tmp_path)
    with open(path, "ab") as fh:
        fh.write(b"\0")
    with pytest.raises(AmosError, match="does not match its manifest"):
        model_io.load_classifier(path)


def test_manifest_with_other_classes_is_refused(trained, tmp_path):
    path = _save(trained, tmp_path)
    mpath = model_io.manifest_path(path)
    data = json.loads(mpath.read_text())
    data["classes"] = ["hard", "loose", "rough", "grass"]
    mpath.write_text(json.dumps(data))
    with pytest.raises(AmosError, match="classes"):
        model_io.load_classifier(path)


def test_swapped_vocabulary_is_refused(trained, tmp_path):
    """A well-formed skops archive of the right shape but with a vocabulary of another size."""
    clf, _ = trained
    path = _save(trained, tmp_path)
    bundle = sio.load(path)
    bundle["centres"] = np.zeros((41, 128), np.float32)
    sio.dump(bundle, path)
    _reseal(path)
    with pytest.raises(AmosError, match="vocabulary"):
        model_io.load_classifier(path)


@pytest.mark.parametrize("content", [None, "{not json", json.dumps({"format": "x"})])
def test_missing_or_malformed_manifest_is_refused(trained, tmp_path, content):
    path = _save(trained, tmp_path)
    mpath = model_io.manifest_path(path)
    if content is None:
        mpath.unlink()
    else:
        mpath.write_text(content)
    with pytest.raises(AmosError, match="manifest"):
        model_io.load_classifier(path)


def test_missing_model_file_is_a_clear_error(tmp_path):
    with pytest.raises(AmosError, match="not found"):
        model_io.load_classifier(tmp_path / "nothing.skops")
