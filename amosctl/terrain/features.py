"""From any image to SIFT descriptors on a fixed working size.

Images of any size, dtype and channel count (gray, gray + alpha, RGB, RGBA) are accepted: they are
centre-cropped to the working aspect ratio (so textures are not stretched, which would change the grain
scale that separates loose from rough), resized with area averaging, and converted to 8-bit gray. SIFT
is OpenCV's keypoint SIFT (rotation invariant, unlike dense SIFT; see
docs/terrain.md#rotation-illumination-and-scale).

A featureless floor gives zero keypoints; that is a valid result (an empty (0, 128) array), not an error.
OpenCV 4.x returns ``None`` descriptors in that case and 5.x an empty array; both are normalised here.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from amosctl.terrain.config import FeatureConfig

DESCRIPTOR_DIM = 128
"""Length of one SIFT descriptor."""


@dataclass(frozen=True, slots=True)
class ImageFeatures:
    """The SIFT output of one image: descriptors and the diameter of each keypoint."""

    descriptors: np.ndarray
    """(n, 128) float32; n may be 0."""
    sizes_px: np.ndarray
    """(n,) float32 keypoint diameters at the working size (px)."""

    @property
    def n_keypoints(self) -> int:
        return int(self.descriptors.shape[0])


def to_working_gray(image: np.ndarray, width: int, height: int) -> np.ndarray:
    """Return ``image`` as a (height, width) uint8 gray image.

    Accepts (H, W), (H, W, 1), (H, W, 2) gray + alpha, (H, W, 3) RGB and (H, W, 4) RGBA of any numeric
    dtype; floats in [0, 1] are scaled to [0, 255], others clipped; NaN and inf become 0.
    Raises ValueError for anything that is not an image (wrong rank, no pixels, non-numeric).
    """
    arr = np.asarray(image)
    if arr.dtype.kind not in "biuf":
        raise ValueError(f"image must be numeric, got dtype {arr.dtype}")
    if arr.ndim == 3 and arr.shape[2] == 1:
        arr = arr[:, :, 0]
    if arr.ndim not in (2, 3) or (arr.ndim == 3 and arr.shape[2] not in (2, 3, 4)):
        raise ValueError(f"image must be H x W or H x W x 1..4, got shape {arr.shape}")
    if arr.shape[0] == 0 or arr.shape[1] == 0:
        raise ValueError(f"image has no pixels (shape {arr.shape})")
    gray = _gray(_to_uint8(arr))
    gray = _crop_to_aspect(gray, width / height)
    if gray.shape == (height, width):
        return np.ascontiguousarray(gray)
    shrinking = gray.shape[0] >= height and gray.shape[1] >= width
    interp = cv2.INTER_AREA if shrinking else cv2.INTER_LINEAR
    return cv2.resize(gray, (width, height), interpolation=interp)


def _gray(arr: np.ndarray) -> np.ndarray:
    """uint8 (H, W[, C]) -> uint8 (H, W); RGB uses OpenCV's BT.601 luma weights."""
    if arr.ndim == 2:
        return arr
    if arr.shape[2] == 2:  # gray + alpha: drop alpha
        return np.ascontiguousarray(arr[:, :, 0])
    return cv2.cvtColor(np.ascontiguousarray(arr[:, :, :3]), cv2.COLOR_RGB2GRAY)


def _to_uint8(arr: np.ndarray) -> np.ndarray:
    """Any numeric dtype -> uint8: floats in [0, 1] and booleans scale to 0..255, wider integers by
    their full range, anything else is clipped; NaN and inf become 0."""
    if arr.dtype == np.uint8:
        return arr
    kind = arr.dtype.kind
    g = np.asarray(arr, dtype=np.float64)
    if kind == "f":
        g = np.where(np.isfinite(g), g, 0.0)
        if g.size and g.max() <= 1.0 and g.min() >= 0.0:
            g = g * 255.0
    elif kind in "iu" and arr.dtype.itemsize > 1:
        g = g / float(np.iinfo(arr.dtype).max) * 255.0
    elif kind == "b":
        g = g * 255.0
    return np.clip(np.rint(g), 0, 255).astype(np.uint8)


def _crop_to_aspect(gray: np.ndarray, aspect: float) -> np.ndarray:
    h, w = gray.shape
    if h < 2 or w < 2:
        return gray
    if w / h > aspect * 1.01:
        new_w = max(1, round(h * aspect))
        x0 = (w - new_w) // 2
        return gray[:, x0 : x0 + new_w]
    if w / h < aspect / 1.01:
        new_h = max(1, round(w / aspect))
        y0 = (h - new_h) // 2
        return gray[y0 : y0 + new_h, :]
    return gray


class SiftExtractor:
    """Keypoint SIFT on the working image. Not thread-safe: one instance per thread."""

    def __init__(self, config: FeatureConfig) -> None:
        # One OpenCV thread: on 2 cores, extra threads gave no gain at 160 x 120 and made the p95 spike
        # (docs/terrain.md#single-thread-worker). This is process-wide; amosctl uses OpenCV nowhere else.
        cv2.setNumThreads(1)
        self.config = config
        self._sift = cv2.SIFT_create(
            nfeatures=config.max_keypoints, contrastThreshold=config.contrast_threshold
        )

    def extract(self, image: np.ndarray) -> ImageFeatures:
        """SIFT descriptors of ``image`` (any size/channels, see :func:`to_working_gray`)."""
        gray = to_working_gray(image, self.config.width_px, self.config.height_px)
        keypoints, desc = self._sift.detectAndCompute(gray, None)
        if desc is None or len(keypoints) == 0:
            return ImageFeatures(np.zeros((0, DESCRIPTOR_DIM), np.float32), np.zeros(0, np.float32))
        # nfeatures caps after detection but ties may exceed it; keep the strongest.
        if len(keypoints) > self.config.max_keypoints:
            order = np.argsort([-k.response for k in keypoints])[: self.config.max_keypoints]
            keypoints = [keypoints[i] for i in order]
            desc = desc[order]
        sizes = np.array([k.size for k in keypoints], dtype=np.float32)
        return ImageFeatures(np.ascontiguousarray(desc, dtype=np.float32), sizes)


def size_histogram(sizes_px: np.ndarray, config: FeatureConfig) -> np.ndarray:
    """L1-normalised histogram of keypoint diameters on log-spaced bins (zeros when no keypoint).

    SIFT descriptors are scale-invariant, which throws away the grain size that separates fine gravel
    from gravel; this block keeps it (docs/terrain.md#rotation-illumination-and-scale).
    """
    n = config.size_bins
    if n == 0:
        return np.zeros(0, np.float32)
    if sizes_px.size == 0:
        return np.zeros(n, np.float32)
    edges = np.geomspace(config.size_min_px, config.size_max_px, n + 1)
    clipped = np.clip(sizes_px, edges[0], edges[-1] * 0.999999)
    hist, _ = np.histogram(clipped, bins=edges)
    return (hist / sizes_px.size).astype(np.float32)
