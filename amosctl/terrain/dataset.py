"""A labelled image folder: ``DATA_DIR/<class>/*.png|jpg|...``, one folder per class.

Images may sit directly in the class folder or in sub-folders of it. A sub-folder is a *group* (one
recording session, e.g. ``hard/flat-s03/``): cross-validation keeps a group's images together, so
near-identical consecutive frames cannot sit on both sides of a fold and flatter the accuracy.
Sub-folders of the same name under different classes are one group (a session that crossed from one
terrain to another, e.g. ``loose/course-s07/`` and ``rough/course-s07/``). Images directly in a class
folder are each their own group.

Scanning is cheap (paths only); images are decoded one at a time while features are extracted, so a data
set larger than memory trains. Files that cannot be decoded, or whose header declares more pixels than
the cap (docs/limits.md#images), are named and skipped; a missing class folder
or a class with too few images is refused before any work is done (by the caller, with the counts here).
"""

from __future__ import annotations

import hashlib
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from amosctl.errors import AmosError
from amosctl.limits import MAX_IMAGE_BYTES, MAX_IMAGE_PIXELS
from amosctl.terrain import imagehead

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp", ".pgm", ".ppm", ".pbm", ".pnm")
"""File endings read as images (case-insensitive); OpenCV decodes them."""


@dataclass(frozen=True, slots=True)
class DataSet:
    """The image files of a data folder, by class."""

    root: Path
    classes: list[str]
    files: list[tuple[Path, int, str]]
    """(path, class index, group), sorted by class then relative path."""
    ignored_dirs: list[str]
    """Sub-folders of ``root`` that are not a class (reported, not read)."""

    def counts(self) -> dict[str, int]:
        out = dict.fromkeys(self.classes, 0)
        for _, label, _ in self.files:
            out[self.classes[label]] += 1
        return out


def scan(root: str | Path, classes: Sequence[str]) -> DataSet:
    """List the image files of each class folder; refuse a missing root or class folder."""
    base = Path(root)
    if not base.is_dir():
        raise AmosError(f"{base}: data folder not found")
    missing = [c for c in classes if not (base / c).is_dir()]
    if missing:
        raise AmosError(
            f"{base}: missing class folder(s): {', '.join(missing)} "
            f"(a data folder needs one sub-folder per class: {', '.join(classes)})"
        )
    files: list[tuple[Path, int, str]] = []
    for i, c in enumerate(classes):
        folder = base / c
        found = sorted(
            p
            for p in folder.rglob("*")
            if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES and not p.name.startswith(".")
        )
        for p in found:
            rel = p.relative_to(base).as_posix()
            group = p.parent.relative_to(folder).as_posix() if p.parent != folder else rel
            files.append((p, i, group))
    ignored = sorted(p.name for p in base.iterdir() if p.is_dir() and p.name not in classes)
    return DataSet(base, list(classes), files, ignored)


def read_image(path: str | Path, max_pixels: int = MAX_IMAGE_PIXELS) -> np.ndarray:
    """Decode an image file to H x W x 3 uint8 RGB (the CameraFrame convention).

    The file's size and its header's declared width x height are checked first (at most
    :data:`~amosctl.limits.MAX_IMAGE_BYTES` and ``max_pixels``, see docs/limits.md#images), so OpenCV
    never allocates for an image the header inflates. Raises ValueError when the file cannot be read,
    is over a bound, or cannot be decoded.
    """
    import cv2

    try:
        with Path(path).open("rb") as fh:
            data = fh.read(MAX_IMAGE_BYTES + 1)
    except OSError as exc:
        raise ValueError(f"cannot read: {exc.strerror or exc}") from None
    if not data:
        raise ValueError("empty file")
    if len(data) > MAX_IMAGE_BYTES:
        raise ValueError(f"file over the {MAX_IMAGE_BYTES} byte cap (docs/limits.md#images)")
    header = imagehead.read_header(data)
    imagehead.check_size(header, max_pixels)
    try:
        bgr = cv2.imdecode(np.frombuffer(data, dtype=np.uint8), cv2.IMREAD_COLOR)
    except cv2.error as exc:  # a header that passed but a body OpenCV still refuses
        raise ValueError(f"not a decodable image: {str(exc).strip().splitlines()[-1]}") from None
    if bgr is None or bgr.size == 0:
        raise ValueError("not a decodable image")
    if bgr.shape[0] * bgr.shape[1] > max_pixels:  # the header lied (e.g. a second TIFF page): refuse
        raise ValueError(f"decoded image over the {max_pixels} px cap")
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


@dataclass(slots=True)
class ReadResult:
    """Images read so far: the readable ones' labels and the unreadable ones' reasons."""

    labels: list[int] = field(default_factory=list)
    groups: list[str] = field(default_factory=list)
    paths: list[Path] = field(default_factory=list)
    unreadable: list[tuple[Path, str]] = field(default_factory=list)
    digest: Any = field(default_factory=hashlib.sha256)

    def data_hash(self) -> str:
        return self.digest.hexdigest()


def iter_images(data: DataSet, result: ReadResult) -> Iterator[np.ndarray]:
    """Yield each readable image (RGB) in ``data.files`` order, recording labels, skips and the hash.

    The hash covers each readable file's path relative to the root (with forward slashes) and its bytes,
    in order, so it identifies the training data independent of where the folder lives.
    """
    for path, label, group in data.files:
        try:
            image = read_image(path)
        except ValueError as exc:
            result.unreadable.append((path, str(exc)))
            continue
        rel = path.relative_to(data.root).as_posix()
        result.digest.update(rel.encode("utf-8") + b"\0")
        result.digest.update(hashlib.sha256(path.read_bytes()).digest())
        result.labels.append(label)
        result.groups.append(group)
        result.paths.append(path)
        yield image
