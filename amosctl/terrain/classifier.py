"""The trained terrain classifier: image -> SIFT -> bag of words (+ keypoint size and count) -> RBF SVM.

The feature vector of one image is three blocks:

* the L1-normalised bag-of-words histogram over the vocabulary (all zeros without keypoints);
* the keypoint-size histogram (grain scale, see :func:`~amosctl.terrain.features.size_histogram`);
* ``log1p(n_keypoints) / log1p(max_keypoints)``, so a featureless floor is a point of its own in feature
  space rather than a crash or an arbitrary class (docs/terrain.md#featureless-frames).

A ``StandardScaler`` + ``SVC(kernel='rbf')`` pipeline classifies it. The class is the argmax of the SVM's
one-vs-rest scores (``decision_function``), so the printed class is always the highest printed score.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from sklearn.pipeline import Pipeline

from amosctl.terrain.config import FeatureConfig
from amosctl.terrain.features import ImageFeatures, SiftExtractor, size_histogram
from amosctl.terrain.vocabulary import encode


@dataclass(frozen=True, slots=True)
class TerrainPrediction:
    """The classifier's answer for one image."""

    cls: str
    """The predicted class (highest score)."""
    scores: dict[str, float]
    """SVM one-vs-rest decision score per class (higher = more that class; not a probability)."""
    confidence: float
    """Margin between the best and the second-best score, clipped to [0, 1]. With the SVM's vote-based
    scores a margin of 1 means the winner beat the runner-up by a full pairwise vote; 0 is a tie."""
    n_keypoints: int
    """SIFT keypoints found in the working image (0 on a featureless floor)."""


def feature_vector(features: ImageFeatures, centres: np.ndarray, config: FeatureConfig) -> np.ndarray:
    """The classifier input of one image (see the module docstring for the three blocks)."""
    bow = encode(features.descriptors, centres)
    sizes = size_histogram(features.sizes_px, config)
    count = np.float32(np.log1p(features.n_keypoints) / np.log1p(config.max_keypoints))
    return np.concatenate([bow, sizes, np.array([count], np.float32)])


def feature_length(vocabulary_size: int, config: FeatureConfig) -> int:
    """Length of :func:`feature_vector` for a vocabulary of ``vocabulary_size`` words."""
    return vocabulary_size + config.size_bins + 1


def confidence_from_scores(scores: np.ndarray) -> float:
    """Best-minus-second score margin clipped to [0, 1] (1.0 when there is one score only)."""
    if scores.size < 2:
        return 1.0
    top2 = np.sort(scores)[-2:]
    return float(np.clip(top2[1] - top2[0], 0.0, 1.0))


class TerrainClassifier:
    """A fitted classifier. Build it with :func:`amosctl.terrain.training.train` or load it with
    :func:`amosctl.terrain.model_io.load_classifier`. One instance per thread (SIFT is not thread-safe)."""

    def __init__(
        self, classes: list[str], features: FeatureConfig, centres: np.ndarray, svm: Pipeline
    ) -> None:
        self.classes = list(classes)
        self.feature_config = features
        self.centres = centres
        self.svm = svm
        self._extractor = SiftExtractor(features)

    @property
    def vocabulary_size(self) -> int:
        return int(self.centres.shape[0])

    def features(self, image: np.ndarray) -> ImageFeatures:
        """SIFT features of ``image`` at this model's working size."""
        return self._extractor.extract(image)

    def vector(self, image: np.ndarray) -> np.ndarray:
        """The classifier input of ``image``."""
        return feature_vector(self.features(image), self.centres, self.feature_config)

    def scores(self, vectors: np.ndarray) -> np.ndarray:
        """(n, n_classes) one-vs-rest scores for (n, n_features) feature vectors."""
        raw = np.asarray(self.svm.decision_function(vectors), dtype=np.float64)
        if raw.ndim == 1:  # two classes: sklearn returns the score of classes_[1]
            raw = np.stack([-raw, raw], axis=1)
        return raw

    def predict(self, image: np.ndarray) -> TerrainPrediction:
        """Classify one image of any size and channel count (see :mod:`amosctl.terrain.features`)."""
        feats = self.features(image)
        vec = feature_vector(feats, self.centres, self.feature_config)
        scores = self.scores(vec[None, :])[0]
        if not np.isfinite(scores).all():
            # the argmax of NaNs is class 0 and its confidence NaN: a label from nothing. Raised, so the
            # worker reports a failure and the gait stays (docs/limits.md#model-files)
            raise ValueError(f"the classifier gave non-finite scores {scores.tolist()}")
        best = int(np.argmax(scores))
        return TerrainPrediction(
            cls=self.classes[best],
            scores={c: float(s) for c, s in zip(self.classes, scores, strict=True)},
            confidence=confidence_from_scores(scores),
            n_keypoints=feats.n_keypoints,
        )
