"""train-terrain and classify-terrain through the real console script."""

from __future__ import annotations

import functools
import json

import pytest
from cli_helpers import run_amosctl

from amosctl.robot import TERRAIN_CLASSES

pytestmark = pytest.mark.slow

CLASSES = list(TERRAIN_CLASSES)
SMALL = """
[training]
descriptors_per_image = 80
kmeans_n_init = 1
c_grid = [1.0, 10.0]
gamma_grid = [0.5, 2.0]
min_images_per_class = 6
"""


_amosctl = functools.partial(run_amosctl, flat_stderr=True)


@pytest.fixture(scope="module")
def trained_dir(tmp_path_factory, texture_set, dataset_writer):
    root = tmp_path_factory.mktemp("cli")
    images, labels = texture_set(12, 500)
    data = dataset_writer(root / "data", images, labels)
    (data / "hard" / "broken.png").write_bytes(b"nope")
    (root / "small.toml").write_text(SMALL)
    out = root / "models" / "t.skops"
    proc = _amosctl(
        "train-terrain",
        str(data),
        "--out",
        str(out),
        "--vocab",
        "30",
        "--cv",
        "3",
        "--config",
        str(root / "small.toml"),
        "--json",
    )
    return root, out, proc


def test_train_terrain_json_report(trained_dir):
    root, out, proc = trained_dir
    assert proc.returncode == 0, proc.stderr
    report = json.loads(proc.stdout)
    assert report["classes"] == CLASSES
    assert report["images_per_class"] == dict.fromkeys(CLASSES, 12)
    assert [u["image"].endswith("broken.png") for u in report["unreadable"]] == [True]
    assert "broken.png" in proc.stderr
    conf = report["confusion"]
    assert sum(map(sum, conf)) == 48
    assert report["cv_accuracy"] == pytest.approx(sum(conf[i][i] for i in range(4)) / 48)
    assert report["cv_accuracy"] >= 0.85
    assert report["vocabulary_size"] == 30
    assert out.exists() and (out.parent / "t.manifest.json").exists()


def test_classify_terrain_json(trained_dir, texture, dataset_writer):
    root, out, _ = trained_dir
    imgs = dataset_writer(root / "new", [texture("rough", 4242), texture("vegetated", 4243)], [2, 3])
    paths = [str(imgs / "rough" / "0000.png"), str(imgs / "vegetated" / "0001.png")]
    proc = _amosctl("classify-terrain", *paths, "--model", str(out), "--json")
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout)
    assert [r["image"] for r in result] == paths
    assert [r["class"] for r in result] == ["rough", "vegetated"]
    for r in result:
        assert set(r["scores"]) == set(CLASSES)
        assert r["class"] == max(r["scores"], key=r["scores"].get)


def test_classify_terrain_table_and_unreadable(trained_dir):
    root, out, _ = trained_dir
    good = root / "data" / "loose" / "0012.png"
    bad = root / "data" / "hard" / "broken.png"
    proc = _amosctl("classify-terrain", str(good), str(bad), "--model", str(out))
    assert proc.returncode == 1
    assert "loose" in proc.stdout
    assert "1 of 2 images could not be read" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_train_terrain_refuses_missing_class_and_bad_vocab(tmp_path):
    (tmp_path / "hard").mkdir()
    proc = _amosctl("train-terrain", str(tmp_path), "--out", str(tmp_path / "m.skops"))
    assert proc.returncode == 1
    assert "missing class folder" in proc.stderr and "Traceback" not in proc.stderr
    for c in CLASSES[1:]:
        (tmp_path / c).mkdir()
    proc = _amosctl("train-terrain", str(tmp_path), "--vocab", "1", "--out", str(tmp_path / "m.skops"))
    assert proc.returncode == 2
    assert "training.vocabulary_size" in proc.stderr and ">= 2" in proc.stderr


def test_train_terrain_refuses_too_few_images(tmp_path, texture_set, dataset_writer):
    images, labels = texture_set(3, 0)
    dataset_writer(tmp_path, images, labels)
    proc = _amosctl("train-terrain", str(tmp_path), "--out", str(tmp_path / "m.skops"))
    assert proc.returncode == 1
    assert "too few images" in proc.stderr and "hard: 3" in proc.stderr


def test_classify_refuses_a_model_without_manifest(trained_dir, tmp_path):
    _, out, _ = trained_dir
    lone = tmp_path / "lone.skops"
    lone.write_bytes(out.read_bytes())
    proc = _amosctl("classify-terrain", str(out), "--model", str(lone))
    assert proc.returncode == 1
    assert "manifest not found" in proc.stderr and "Traceback" not in proc.stderr


def test_bad_config_names_file_key_and_range(tmp_path):
    for c in CLASSES:
        (tmp_path / c).mkdir()
    bad = tmp_path / "bad.toml"
    bad.write_text("[training]\ncv_folds = 40\n")
    proc = _amosctl("train-terrain", str(tmp_path), "--config", str(bad))
    assert proc.returncode == 2
    assert "bad.toml" in proc.stderr and "training.cv_folds" in proc.stderr and "<= 20" in proc.stderr
    bad.write_text("[runtime]\nwindow = 3\nagreement = 4\n")
    proc = _amosctl("train-terrain", str(tmp_path), "--config", str(bad))
    assert proc.returncode == 2 and "agreement must be <= window" in proc.stderr


def test_classify_as_a_library_gives_what_the_command_prints(trained_dir):
    from amosctl.app.terrain import classify

    root, out, _ = trained_dir
    good, bad = root / "data" / "loose" / "0012.png", root / "data" / "hard" / "broken.png"
    result = classify([good, bad], str(out))
    proc = _amosctl("classify-terrain", str(good), str(bad), "--model", str(out), "--json")
    assert json.loads(proc.stdout) == result.as_list()
    assert result.classes == tuple(CLASSES) and result.images[1].cls is None
    assert str(result.failure()) == "1 of 2 images could not be read"


def test_train_as_a_library_warns_through_the_callback(tmp_path, texture_set, dataset_writer):
    from amosctl.app.terrain import TrainRequest, train
    from amosctl.errors import AmosError

    images, labels = texture_set(3, 0)
    dataset_writer(tmp_path, images, labels)
    (tmp_path / "notes").mkdir()
    warnings: list[tuple[str, str | None]] = []
    request = TrainRequest(tmp_path, tmp_path / "m.skops")
    with pytest.raises(AmosError, match="too few images"):
        train(request, on_warning=lambda summary, detail: warnings.append((summary, detail)))
    assert warnings == [("ignored folders (not a class):", "notes")]


def test_train_terrain_without_cv_trains_a_one_session_capture(tmp_path, texture_set):
    """What ``terrain-capture --per-class 12`` writes (one session of 12 frames per class) cannot be
    cross-validated by session; ``--cv 0`` trains it anyway and says what is missing: no cv_accuracy,
    figures of the training images with a note, C and gamma at the grids' middles, an uncalibrated model
    that still loads (its self-test passes) and classifies."""
    import cv2

    from amosctl.terrain.model_io import load_classifier

    images, labels = texture_set(12, 700)
    for n, (img, y) in enumerate(zip(images, labels, strict=True)):
        folder = tmp_path / "data" / CLASSES[y] / f"{CLASSES[y]}-s00"
        folder.mkdir(parents=True, exist_ok=True)
        assert cv2.imwrite(str(folder / f"{n:04d}.png"), cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
    (tmp_path / "small.toml").write_text(SMALL)
    out = tmp_path / "m.skops"
    base = ("train-terrain", str(tmp_path / "data"), "--out", str(out), "--vocab", "30")
    base += ("--config", str(tmp_path / "small.toml"))
    refused = _amosctl(*base, "--cv", "2")
    assert refused.returncode == 1 and "too few recording sessions" in refused.stderr
    one = _amosctl(*base, "--cv", "1")
    assert one.returncode == 2 and "cv_folds must be 0" in one.stderr
    proc = _amosctl(*base, "--cv", "0", "--json")
    assert proc.returncode == 0, proc.stderr
    report = json.loads(proc.stdout)
    assert report["cv_accuracy"] is None and report["cv_folds"] == 0 and report["cv_fold_accuracies"] == []
    assert report["note"] == "no cross-validation: the training accuracy says nothing about new ground"
    assert report["evaluation"] == "training images" and report["temperature"] is None
    assert report["best_c"] == 10.0  # the upper middle of c_grid = [1, 10]
    assert sum(map(sum, report["confusion"])) == 48
    clf, manifest = load_classifier(out)
    assert manifest.cv_accuracy is None and manifest.cv_folds == 0 and manifest.self_test is not None
    assert clf.calibration.temperature is None
    assert not clf.predict(images[0]).calibrated
    table = _amosctl(*base, "--cv", "0", "--force")
    assert table.returncode == 0, table.stderr
    assert "no cross-validation: the training accuracy says nothing about new ground" in table.stdout
    assert "per class (training images)" in table.stdout
