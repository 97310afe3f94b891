"""Images of any shape and dtype reach SIFT at the working size; featureless images are valid."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from amosctl.terrain.config import FeatureConfig
from amosctl.terrain.features import DESCRIPTOR_DIM, SiftExtractor, size_histogram, to_working_gray


@settings(max_examples=60, deadline=None)
@given(
    arrays(
        dtype=st.sampled_from([np.uint8, np.uint16, np.float32, np.float64, np.int32, np.bool_]),
        shape=st.tuples(st.integers(1, 40), st.integers(1, 40), st.sampled_from([0, 1, 2, 3, 4])).map(
            lambda s: s[:2] if s[2] == 0 else s
        ),
        elements=None,
    )
)
def test_any_image_becomes_working_gray(image):
    gray = to_working_gray(image, 32, 24)
    assert gray.shape == (24, 32)
    assert gray.dtype == np.uint8


def test_rgb_to_gray_uses_luma_and_keeps_uniform_values():
    rgb = np.zeros((30, 40, 3), np.uint8)
    rgb[..., 0], rgb[..., 1], rgb[..., 2] = 200, 100, 50
    gray = to_working_gray(rgb, 40, 30)
    expected = round(0.299 * 200 + 0.587 * 100 + 0.114 * 50)
    assert np.all(np.abs(gray.astype(int) - expected) <= 1)


def test_float_unit_range_is_scaled_and_nan_is_zero():
    img = np.full((10, 10), 0.5)
    img[0, 0] = np.nan
    gray = to_working_gray(img, 10, 10)
    assert gray[5, 5] in (127, 128)
    assert gray[0, 0] == 0


def test_wide_image_is_centre_cropped_not_stretched():
    # left and right thirds black, middle white: a 4:3 crop of a 12:3 image keeps only the middle.
    img = np.zeros((30, 120), np.uint8)
    img[:, 40:80] = 255
    gray = to_working_gray(img, 40, 30)
    assert gray.mean() > 250


@pytest.mark.parametrize("shape", [(0, 5), (5, 0, 3), (4,), (3, 3, 5), (2, 2, 2, 2)])
def test_non_images_are_refused(shape):
    with pytest.raises(ValueError):
        to_working_gray(np.zeros(shape, np.uint8), 16, 16)


def test_blank_image_gives_empty_descriptors():
    feats = SiftExtractor(FeatureConfig()).extract(np.full((120, 160, 3), 128, np.uint8))
    assert feats.descriptors.shape == (0, DESCRIPTOR_DIM)
    assert feats.sizes_px.shape == (0,)


def test_keypoints_are_capped(texture):
    cfg = FeatureConfig(max_keypoints=25)
    feats = SiftExtractor(cfg).extract(texture("rough", 3))
    assert 0 < feats.n_keypoints <= 25
    assert feats.descriptors.dtype == np.float32


def test_rotation_keeps_keypoint_count_close(texture):
    img = texture("vegetated", 5)
    ext = SiftExtractor(FeatureConfig(width_px=160, height_px=120, max_keypoints=5000))
    n0 = ext.extract(img).n_keypoints
    rotated = cv2.rotate(img, cv2.ROTATE_180)
    n1 = ext.extract(rotated).n_keypoints
    assert abs(n0 - n1) <= 0.2 * n0


def test_size_histogram_bins_by_diameter():
    cfg = FeatureConfig(size_bins=4, size_min_px=1.0, size_max_px=16.0)  # edges 1, 2, 4, 8, 16
    hist = size_histogram(np.array([1.5, 3.0, 3.5, 100.0], np.float32), cfg)
    np.testing.assert_allclose(hist, [0.25, 0.5, 0.0, 0.25])
    assert size_histogram(np.zeros(0, np.float32), cfg).tolist() == [0, 0, 0, 0]


def test_dark_uint8_image_is_not_rescaled():
    """A nearly black 8-bit frame stays nearly black (only floats in [0, 1] are scaled)."""
    assert to_working_gray(np.ones((12, 16, 3), np.uint8), 16, 12).max() == 1
    assert to_working_gray(np.full((12, 16), 1000, np.uint16), 16, 12).max() == round(1000 / 65535 * 255)
