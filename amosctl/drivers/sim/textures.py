"""Visual textures per terrain class, so the camera sees what the robot walks on.

Rough (gravel) and vegetated (grass) use scikit-image's CC0 photographs ``gravel()`` and ``grass()``
(grey, tinted here); hard (floor tiles) and loose (fine gravel) are procedural, since no photograph of
them installs offline. Every texture is a pure function of (class, seed) and cached.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

TEXTURE_SIZE = 256
"""Edge length of every texture image (px)."""

_TINT = {
    "hard": (0.80, 0.76, 0.70),
    "loose": (0.78, 0.70, 0.58),
    "rough": (0.72, 0.70, 0.68),
    "vegetated": (0.45, 0.85, 0.35),
}


def _photo(name: str, seed: int) -> np.ndarray:
    from skimage import data

    img = getattr(data, name)().astype(np.float32) / 255.0  # 512 x 512 grey
    rng = np.random.default_rng(seed)
    y, x = rng.integers(0, img.shape[0] - TEXTURE_SIZE, size=2)
    return img[y : y + TEXTURE_SIZE, x : x + TEXTURE_SIZE]


def _smooth_noise(rng: np.random.Generator, cells: int) -> np.ndarray:
    """Value noise: a random grid upsampled bilinearly to the texture size, in [0, 1]."""
    grid = rng.random((cells + 1, cells + 1))
    t = np.linspace(0, cells, TEXTURE_SIZE, endpoint=False)
    i = t.astype(int)
    f = t - i
    rows = grid[i] * (1 - f)[:, None] + grid[i + 1] * f[:, None]
    return rows[:, i] * (1 - f)[None, :] + rows[:, i + 1] * f[None, :]


def _floor(seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    img = 0.75 + 0.15 * (_smooth_noise(rng, 6) - 0.5) + rng.normal(0, 0.02, (TEXTURE_SIZE, TEXTURE_SIZE))
    grout = np.zeros((TEXTURE_SIZE, TEXTURE_SIZE), bool)
    grout[::64, :] = grout[1::64, :] = True
    grout[:, ::64] = grout[:, 1::64] = True
    img[grout] *= 0.55
    return img


def _fine_gravel(seed: int) -> np.ndarray:
    import cv2

    rng = np.random.default_rng(seed)
    img = np.full((TEXTURE_SIZE, TEXTURE_SIZE), 0.3, np.float32)
    count = int(2.2 * TEXTURE_SIZE * TEXTURE_SIZE / (np.pi * 2.0**2))
    for _ in range(count):
        x, y = rng.integers(0, TEXTURE_SIZE, size=2)
        a = int(rng.integers(1, 4))
        b = max(1, int(a * rng.uniform(0.55, 1.0)))
        cv2.ellipse(
            img,
            (int(x), int(y)),
            (a, b),
            float(rng.uniform(0, 180)),
            0,
            360,
            float(rng.uniform(0.35, 1.0)),
            -1,
            cv2.LINE_AA,
        )
    img = cv2.GaussianBlur(img, (0, 0), 0.6)
    return img + rng.normal(0, 0.02, img.shape).astype(np.float32)


@lru_cache(maxsize=32)
def terrain_texture(terrain: str, seed: int = 0) -> bytes:
    """RGB texture bytes (TEXTURE_SIZE^2 x 3, uint8, row-major) for a terrain class."""
    if terrain == "rough":
        grey = _photo("gravel", seed)
    elif terrain == "vegetated":
        grey = _photo("grass", seed)
    elif terrain == "loose":
        grey = _fine_gravel(seed)
    elif terrain == "hard":
        grey = _floor(seed)
    else:
        raise ValueError(f"unknown terrain class {terrain!r}")
    rgb = np.clip(grey[..., None] * np.array(_TINT[terrain], np.float32) * 255.0, 0, 255)
    return rgb.astype(np.uint8).tobytes()
