"""Fixtures for the terrain tests: seeded procedural textures of the four classes, and small configs.

The textures follow the recipe in docs/terrain.md#procedural-textures: plain floors with stains and grout
(hard), small grains (loose), large shaded stones (rough), and line blades (vegetated), then a shared
camera stage (illumination gradient, gain, tint, noise). They are a test fixture, not training data for
the robot: they are easier than real ground and do not transfer to it.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np
import pytest

from amosctl.robot import TERRAIN_CLASSES
from amosctl.terrain.config import FeatureConfig, TrainingConfig

CLASSES = list(TERRAIN_CLASSES)


def _stains(rng: np.random.Generator, h: int, w: int, cells: int) -> np.ndarray:
    grid = rng.normal(0, 1, (cells, cells)).astype(np.float32)
    return cv2.resize(grid, (w, h), interpolation=cv2.INTER_CUBIC)


def _grains(
    rng: np.random.Generator, h: int, w: int, rmin: float, rmax: float, coverage: float, shade: bool
) -> np.ndarray:
    base = rng.uniform(60, 150, 3)
    img = np.full((h, w, 3), base * 0.45, np.float32)
    n = int(coverage * h * w / (np.pi * ((rmin + rmax) / 2) ** 2))
    for _ in range(n):
        x, y = rng.uniform(-rmax, w + rmax), rng.uniform(-rmax, h + rmax)
        a = rng.uniform(rmin, rmax)
        b = a * rng.uniform(0.55, 1.0)
        ang = rng.uniform(0, 180)
        col = base * rng.uniform(0.6, 1.5)
        centre = (int(x), int(y))
        cv2.ellipse(img, centre, (max(1, int(a)), max(1, int(b))), ang, 0, 360, tuple(map(float, col)), -1)
        if shade and a >= 4:
            hi = tuple(float(min(255.0, c * 1.3)) for c in col)
            cv2.ellipse(
                img,
                (int(x - a / 4), int(y - b / 4)),
                (int(a / 2), max(1, int(b * 0.45))),
                ang,
                0,
                360,
                hi,
                -1,
            )
            lo = tuple(float(c * 0.45) for c in col)
            cv2.ellipse(img, centre, (int(a), max(1, int(b))), ang, 20, 160, lo, max(1, int(a * 0.15)))
    return img


def _grass(rng: np.random.Generator, h: int, w: int, s: float) -> np.ndarray:
    img = np.full((h, w, 3), (55, 60, 40), np.float32)  # RGB soil
    lean = rng.uniform(-30, 30)
    for _ in range(int(rng.uniform(1500, 3000) * h * w / (320 * 240))):
        x, y = rng.uniform(0, w), rng.uniform(0, h + 30)
        length = rng.uniform(10, 40) * s * w / 320
        t = np.deg2rad(90 + lean + rng.normal(0, 25))
        g = rng.uniform(80, 200)
        end = (int(x + length * np.cos(t)), int(y - length * np.sin(t)))
        cv2.line(
            img, (int(x), int(y)), end, (rng.uniform(30, 0.8 * g), g, rng.uniform(20, 70)), 1, cv2.LINE_AA
        )
    return img


def make_texture(cls: str, seed: int, h: int = 120, w: int = 160) -> np.ndarray:
    """One seeded H x W x 3 uint8 RGB image of ``cls``."""
    rng = np.random.default_rng(seed)
    s = rng.uniform(0.8, 1.25) * w / 320  # grain scale relative to a 320-px-wide view
    if cls == "hard":
        base = rng.uniform(70, 190, 3)
        img = base[None, None, :] * (1 + 0.08 * _stains(rng, h, w, 6)[:, :, None])
        img = img + rng.normal(0, rng.uniform(1.5, 5), (h, w, 1))
        if rng.random() < 2 / 3:
            spacing = int(rng.uniform(40, 110) * s * 2)
            for x in range(int(rng.uniform(0, spacing)), w, max(8, spacing)):
                cv2.line(img, (x, 0), (x, h), tuple(float(c * 0.6) for c in base), 1)
            for y in range(int(rng.uniform(0, spacing)), h, max(8, spacing)):
                cv2.line(img, (0, y), (w, y), tuple(float(c * 0.6) for c in base), 1)
        img = img.astype(np.float32)
    elif cls == "loose":
        img = _grains(rng, h, w, max(1.0, 2 * s), max(1.5, 6 * s), 2.2, shade=False)
        img = cv2.GaussianBlur(img, (0, 0), 0.6) + rng.normal(0, 6, (h, w, 1)).astype(np.float32)
    elif cls == "rough":
        img = _grains(rng, h, w, 12 * s, 36 * s, 3.2, shade=True)
        img = img + rng.normal(0, 4, (h, w, 1)).astype(np.float32)
    elif cls == "vegetated":
        img = _grass(rng, h, w, s * 320 / w)
    else:
        raise ValueError(cls)
    # camera stage: illumination gradient, gain, tint, sensor noise
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    ang = rng.uniform(0, 2 * np.pi)
    grad = (np.cos(ang) * xx / w + np.sin(ang) * yy / h) * rng.uniform(0.1, 0.5)
    img = img * (1 + grad - grad.mean())[:, :, None] * rng.uniform(0.7, 1.3) * rng.uniform(0.9, 1.1, 3)
    img = img + rng.normal(0, 2, img.shape)
    return np.clip(img, 0, 255).astype(np.uint8)


@pytest.fixture(scope="session")
def texture() -> Callable[..., np.ndarray]:
    return make_texture


@pytest.fixture(scope="session")
def texture_set() -> Callable[[int, int], tuple[list[np.ndarray], list[int]]]:
    """``texture_set(per_class, seed0)`` -> (images, labels) over :data:`CLASSES`."""

    def build(per_class: int, seed0: int) -> tuple[list[np.ndarray], list[int]]:
        images, labels = [], []
        for i, c in enumerate(CLASSES):
            for j in range(per_class):
                images.append(make_texture(c, seed0 + 1000 * i + j))
                labels.append(i)
        return images, labels

    return build


@pytest.fixture(scope="session")
def small_features() -> FeatureConfig:
    return FeatureConfig(width_px=160, height_px=120, max_keypoints=200)


@pytest.fixture(scope="session")
def small_training() -> TrainingConfig:
    return TrainingConfig(
        vocabulary_size=40,
        descriptors_per_image=80,
        cv_folds=3,
        c_grid=[1.0, 10.0],
        gamma_grid=[0.5, 2.0],
        min_images_per_class=6,
        kmeans_n_init=1,
    )


def write_dataset(root: Path, images: list[np.ndarray], labels: list[int], ext: str = ".png") -> Path:
    """Write images as ``root/<class>/<n>.ext`` (BGR on disk, as OpenCV writes)."""
    for n, (img, y) in enumerate(zip(images, labels, strict=True)):
        folder = root / CLASSES[y]
        folder.mkdir(parents=True, exist_ok=True)
        ok = cv2.imwrite(str(folder / f"{n:04d}{ext}"), cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
        assert ok
    return root


@pytest.fixture(scope="session")
def dataset_writer() -> Callable[..., Path]:
    return write_dataset


PHOTO_CLASSES = {"hard": "brick", "rough": "gravel", "vegetated": "grass"}
"""scikit-image's offline CC0 photographs and the class each stands for
(docs/terrain.md#offline-photographs)."""


def photo_crop(photo: np.ndarray, seed: int, rows: tuple[int, int], h: int = 120, w: int = 160) -> np.ndarray:
    """A random view of ``photo`` restricted to ``rows`` (so train and test crops never overlap):
    zoom 0.8-1.25, rotation +-20 deg, gain 0.6-1.4, noise; returned as an h x w uint8 gray image."""
    rng = np.random.default_rng(seed)
    zoom = rng.uniform(0.8, 1.25)
    ch, cw = int(192 * zoom), int(256 * zoom)
    y0 = int(rng.integers(rows[0], rows[1] - ch + 1))
    x0 = int(rng.integers(0, photo.shape[1] - cw + 1))
    crop = photo[y0 : y0 + ch, x0 : x0 + cw].astype(np.float32)
    rot = cv2.getRotationMatrix2D((cw / 2, ch / 2), rng.uniform(-20, 20), 1.0)
    crop = cv2.warpAffine(crop, rot, (cw, ch), borderMode=cv2.BORDER_REFLECT)
    crop = cv2.resize(crop, (w, h), interpolation=cv2.INTER_AREA) * rng.uniform(0.6, 1.4)
    crop = crop + rng.normal(0, 3, crop.shape)
    return np.clip(crop, 0, 255).astype(np.uint8)


def photo_set(
    per_class: int, seed0: int, rows: tuple[int, int]
) -> tuple[list[np.ndarray], list[int], list[str]]:
    """Crops of the three photographs from ``rows``: (images, labels, class names)."""
    from skimage import data

    classes = list(PHOTO_CLASSES)
    images, labels = [], []
    for i, c in enumerate(classes):
        photo = getattr(data, PHOTO_CLASSES[c])()
        for j in range(per_class):
            images.append(photo_crop(photo, seed0 + 1000 * i + j, rows))
            labels.append(i)
    return images, labels, classes


@pytest.fixture(scope="session")
def photos() -> Callable[..., tuple[list[np.ndarray], list[int], list[str]]]:
    return photo_set


@pytest.fixture(scope="session")
def trained(texture_set, small_features, small_training):
    """A classifier trained once on 20 generated images per class: (classifier, report)."""
    from amosctl.terrain.training import extract_features, train

    images, labels = texture_set(20, 0)
    feats = extract_features(images, small_features, len(images))
    return train(feats, labels, CLASSES, small_features, small_training)
