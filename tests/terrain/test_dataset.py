"""Data folders: one folder per class, any common format, unreadable files named and skipped."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from amosctl.errors import AmosError
from amosctl.robot import TERRAIN_CLASSES
from amosctl.terrain import dataset

CLASSES = list(TERRAIN_CLASSES)


def test_scan_finds_images_of_every_format(tmp_path, texture):
    img = texture("rough", 1)
    for k, ext in enumerate([".png", ".jpg", ".JPEG", ".bmp", ".tif", ".webp"]):
        for c in CLASSES:
            (tmp_path / c).mkdir(exist_ok=True)
            assert cv2.imwrite(str(tmp_path / c / f"{k}{ext}"), cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
    (tmp_path / "hard" / "notes.txt").write_text("not an image")
    (tmp_path / "extra").mkdir()
    data = dataset.scan(tmp_path, CLASSES)
    assert data.counts() == dict.fromkeys(CLASSES, 6)
    assert data.ignored_dirs == ["extra"]
    read = dataset.ReadResult()
    images = list(dataset.iter_images(data, read))
    assert len(images) == 24 and not read.unreadable
    png = images[0]
    assert png.shape == img.shape
    np.testing.assert_array_equal(png, img)  # lossless, and RGB order restored


def test_missing_class_folder_is_named(tmp_path):
    for c in ("hard", "loose"):
        (tmp_path / c).mkdir()
    with pytest.raises(AmosError, match="missing class folder.*rough, vegetated"):
        dataset.scan(tmp_path, CLASSES)


def test_missing_data_folder(tmp_path):
    with pytest.raises(AmosError, match="not found"):
        dataset.scan(tmp_path / "nope", CLASSES)


def test_unreadable_images_are_named_and_skipped(tmp_path, texture):
    for c in CLASSES:
        (tmp_path / c).mkdir()
        cv2.imwrite(str(tmp_path / c / "good.png"), texture(c, 2))
    (tmp_path / "loose" / "broken.png").write_bytes(b"\x89PNG garbage")
    (tmp_path / "loose" / "empty.jpg").write_bytes(b"")
    data = dataset.scan(tmp_path, CLASSES)
    read = dataset.ReadResult()
    images = list(dataset.iter_images(data, read))
    assert len(images) == 4
    assert sorted(p.name for p, _ in read.unreadable) == ["broken.png", "empty.jpg"]
    assert read.labels == [0, 1, 2, 3]


def test_data_hash_depends_on_content_not_location(tmp_path, texture):
    def build(root, seed):
        for c in CLASSES:
            (root / c).mkdir(parents=True)
            cv2.imwrite(str(root / c / "a.png"), texture(c, seed))
        read = dataset.ReadResult()
        list(dataset.iter_images(dataset.scan(root, CLASSES), read))
        return read.data_hash()

    assert build(tmp_path / "x", 1) == build(tmp_path / "y", 1)
    assert build(tmp_path / "z", 1) != build(tmp_path / "w", 2)


def test_sub_folders_are_groups(tmp_path, texture):
    for c in CLASSES:
        for s in ("s1", "s2"):
            (tmp_path / c / s).mkdir(parents=True)
            cv2.imwrite(str(tmp_path / c / s / "0.png"), texture(c, 3))
        cv2.imwrite(str(tmp_path / c / "loose.png"), texture(c, 4))
    data = dataset.scan(tmp_path, CLASSES)
    groups = {p.relative_to(tmp_path).as_posix(): g for p, _, g in data.files}
    assert groups["hard/s1/0.png"] == groups["loose/s1/0.png"] == "s1"  # one session, two classes
    assert groups["hard/s2/0.png"] == "s2"
    assert groups["hard/loose.png"] == "hard/loose.png"
    assert data.counts() == dict.fromkeys(CLASSES, 3)
