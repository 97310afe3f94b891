"""The visual vocabulary: k-means centres of SIFT descriptors, and bag-of-words encoding.

Only the centres (a plain float32 array) are kept: encoding is a numpy nearest-centre search, which gives
the same words as ``MiniBatchKMeans.predict`` at 2-4x less cost (docs/terrain.md#per-frame-latency), and keeps
the persisted model free of estimator objects that are not needed at inference.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from sklearn.cluster import MiniBatchKMeans

from amosctl.terrain.config import TrainingConfig
from amosctl.terrain.features import DESCRIPTOR_DIM


def fit_vocabulary(descriptor_sets: Sequence[np.ndarray], config: TrainingConfig) -> np.ndarray:
    """Fit ``config.vocabulary_size`` centres on a sample of each image's descriptors.

    At most ``descriptors_per_image`` descriptors are drawn from each image, so that texture-rich images
    do not dominate the vocabulary. Raises ValueError when there are fewer descriptors than words.
    """
    rng = np.random.default_rng(config.seed)
    sample: list[np.ndarray] = []
    for d in descriptor_sets:
        if d.shape[0] > config.descriptors_per_image:
            d = d[rng.choice(d.shape[0], config.descriptors_per_image, replace=False)]
        if d.shape[0]:
            sample.append(d)
    data = np.concatenate(sample) if sample else np.zeros((0, DESCRIPTOR_DIM), np.float32)
    k = config.vocabulary_size
    if data.shape[0] < k:
        raise ValueError(
            f"only {data.shape[0]} SIFT descriptors in the training images, fewer than the {k} words "
            "asked for: use a smaller vocabulary or more textured images"
        )
    kmeans = MiniBatchKMeans(
        n_clusters=k,
        batch_size=config.kmeans_batch_size,
        n_init=config.kmeans_n_init,
        random_state=config.seed,
    )
    # float64: sklearn's k-means++ upcasts float32 distance blocks chunk by chunk, which measured
    # 1.5-4x slower here than fitting on a float64 copy.
    kmeans.fit(data.astype(np.float64))
    return np.ascontiguousarray(kmeans.cluster_centers_, dtype=np.float32)


def encode(descriptors: np.ndarray, centres: np.ndarray) -> np.ndarray:
    """L1-normalised word histogram of one image; all zeros when it has no descriptors."""
    k = centres.shape[0]
    if descriptors.shape[0] == 0:
        return np.zeros(k, np.float32)
    # argmin ||d - c||^2 = argmin (||c||^2 - 2 d.c): the ||d||^2 term is the same for every centre.
    scores = (centres * centres).sum(axis=1)[None, :] - 2.0 * (descriptors @ centres.T)
    words = scores.argmin(axis=1)
    hist = np.bincount(words, minlength=k).astype(np.float32)
    return hist / float(descriptors.shape[0])
