"""The trained terrain classifier: image -> SIFT -> bag of words (+ keypoint size and count) -> RBF SVM.

The feature vector of one image is three blocks:

* the L1-normalised bag-of-words histogram over the vocabulary (all zeros without keypoints);
* the keypoint-size histogram (grain scale, see :func:`~amosctl.terrain.features.size_histogram`);
* ``log1p(n_keypoints) / log1p(max_keypoints)``, so a featureless floor is a point of its own in feature
  space rather than a crash or an arbitrary class (docs/terrain.md#featureless-frames).

A ``StandardScaler`` + ``SVC(kernel='rbf')`` pipeline classifies it. The class is the argmax of the SVM's
one-vs-rest scores (``decision_function``), so the printed class is always the highest printed score.

Two numbers say how far to trust the class (docs/terrain.md#confidence-and-out-of-distribution):

* ``probabilities``: ``softmax(scores / T)``, with the temperature ``T`` fitted at training on the
  out-of-fold scores of the cross-validation (the NLL minimum, kept from claiming more than the folds'
  accuracy, :func:`fit_temperature`); ``confidence`` is the winner's probability. A model saved
  without a temperature (trained before, or without CV) uses T = 1 and says ``calibrated: false``.
* ``ood_score``: the distance, in the scaler's standardised space, from the image's vector to the nearest
  class centroid, divided by the median of the training images' distances to their own centroid
  (:data:`OOD_PERCENTILE`): about 1 or below for an image like the training ones, above for one unlike
  them (white noise scores about 2 on the test textures; it is a warning sign, not a proof). A model
  saved without its centroids derives them from its support vectors (``ood_basis`` says which).
"""

from __future__ import annotations

from dataclasses import dataclass, field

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
    """The predicted class's probability (see ``probabilities``)."""
    n_keypoints: int
    """SIFT keypoints found in the working image (0 on a featureless floor)."""
    probabilities: dict[str, float] = field(default_factory=dict)
    """Probability per class: the softmax of the scores at the model's temperature."""
    calibrated: bool = False
    """True when the temperature was fitted on held-out scores; False: T = 1, not a calibrated figure."""
    ood_score: float | None = None
    """Distance to the nearest class centroid over the training images' median distance (<= ~1: like
    the training images; see the module docstring)."""


OOD_PERCENTILE = 50.0
"""The percentile of the training images' distances to their own class centroid that scales the
out-of-distribution score to 1: the median, so 1 is as far as a typical training image (a higher
percentile let white noise score below 1 on the test textures, docs/terrain.md)."""


@dataclass(frozen=True, slots=True)
class Calibration:
    """What turns scores into probabilities and a vector into an out-of-distribution score."""

    temperature: float | None
    """Softmax temperature fitted on out-of-fold scores; None: not fitted (T = 1 is used)."""
    centroids: np.ndarray
    """(n_classes, n_features) class centroids in the scaler's standardised space."""
    ood_reference: float
    """The :data:`OOD_PERCENTILE` distance of the reference vectors to their own centroid (> 0)."""
    ood_basis: str
    """What the centroids were computed from: ``"training images"`` or ``"support vectors"``."""


def softmax(scores: np.ndarray, temperature: float) -> np.ndarray:
    """Row-wise ``softmax(scores / temperature)`` (stable for large scores)."""
    z = np.asarray(scores, dtype=np.float64) / temperature
    z = z - z.max(axis=-1, keepdims=True)
    e = np.exp(z)
    return e / e.sum(axis=-1, keepdims=True)


def fit_temperature(scores: np.ndarray, labels: np.ndarray) -> float:
    """The softmax temperature for held-out ``scores`` of true ``labels``: the one minimising the negative
    log-likelihood (a bounded search on log T over [0.01, 100]; the NLL is unimodal in T for these
    scores), raised where needed so the mean confidence does not exceed the accuracy those scores can
    vouch for, Laplace's (k + 1) / (n + 2) for k of n right. Without that bound a set the folds got all
    right drives T to its floor and every probability to 1.00 again: the NLL keeps falling as T does."""
    from scipy.optimize import brentq, minimize_scalar

    y = np.asarray(labels, dtype=np.int64)
    rows = np.arange(len(y))

    def nll(log_t: float) -> float:
        p = softmax(scores, float(np.exp(log_t)))[rows, y]
        return float(-np.mean(np.log(np.clip(p, 1e-300, None))))

    lo, hi = np.log(0.01), np.log(100.0)
    log_t = float(minimize_scalar(nll, bounds=(lo, hi), method="bounded").x)
    right = int((np.argmax(scores, axis=1) == y).sum())
    vouched = (right + 1) / (len(y) + 2)

    def excess(lt: float) -> float:
        return float(softmax(scores, float(np.exp(lt))).max(axis=1).mean() - vouched)

    if excess(log_t) > 0 and excess(hi) < 0:
        log_t = float(brentq(excess, log_t, hi))
    return float(np.exp(log_t))


def centroid_calibration(
    vectors: np.ndarray, labels: np.ndarray, n_classes: int, temperature: float | None, basis: str
) -> Calibration:
    """Centroids and the OOD reference distance of standardised ``vectors`` labelled ``labels``."""
    y = np.asarray(labels, dtype=np.int64)
    empty = np.zeros(vectors.shape[1])
    centroids = np.stack([vectors[y == c].mean(axis=0) if (y == c).any() else empty
                          for c in range(n_classes)])  # fmt: skip
    own = np.linalg.norm(vectors - centroids[y], axis=1)
    reference = float(np.percentile(own, OOD_PERCENTILE)) if own.size else 1.0
    return Calibration(temperature, centroids, reference if reference > 0 else 1.0, basis)


def support_vector_calibration(svm: Pipeline, n_classes: int) -> Calibration:
    """For a model saved without centroids: centroids of each class's support vectors (the training
    images nearest the class boundaries, so the reference distance is larger than the training images'
    would be and the score errs low), and no temperature."""
    svc = svm.steps[-1][1]
    counts = np.asarray(svc.n_support_, dtype=np.int64)
    labels = np.repeat(np.arange(len(counts)), counts)
    return centroid_calibration(np.asarray(svc.support_vectors_, np.float64), labels, n_classes, None,
                                "support vectors")  # fmt: skip


def feature_vector(features: ImageFeatures, centres: np.ndarray, config: FeatureConfig) -> np.ndarray:
    """The classifier input of one image (see the module docstring for the three blocks)."""
    bow = encode(features.descriptors, centres)
    sizes = size_histogram(features.sizes_px, config)
    count = np.float32(np.log1p(features.n_keypoints) / np.log1p(config.max_keypoints))
    return np.concatenate([bow, sizes, np.array([count], np.float32)])


def feature_length(vocabulary_size: int, config: FeatureConfig) -> int:
    """Length of :func:`feature_vector` for a vocabulary of ``vocabulary_size`` words."""
    return vocabulary_size + config.size_bins + 1


class TerrainClassifier:
    """A fitted classifier. Build it with :func:`amosctl.terrain.training.train` or load it with
    :func:`amosctl.terrain.model_io.load_classifier`. One instance per thread (SIFT is not thread-safe)."""

    def __init__(
        self,
        classes: list[str],
        features: FeatureConfig,
        centres: np.ndarray,
        svm: Pipeline,
        calibration: Calibration | None = None,
    ) -> None:
        self.classes = list(classes)
        self.feature_config = features
        self.centres = centres
        self.svm = svm
        self.calibration = calibration or support_vector_calibration(svm, len(self.classes))
        """Temperature and centroids; derived from the support vectors when not given."""
        self._extractor = SiftExtractor(features)

    def standardised(self, vectors: np.ndarray) -> np.ndarray:
        """Feature vectors in the scaler's standardised space (where the centroids live)."""
        return np.asarray(self.svm.steps[0][1].transform(vectors), dtype=np.float64)

    def ood_scores(self, vectors: np.ndarray) -> np.ndarray:
        """(n,) out-of-distribution scores of (n, n_features) feature vectors (module docstring)."""
        z = self.standardised(vectors)
        cal = self.calibration
        d = np.linalg.norm(z[:, None, :] - cal.centroids[None, :, :], axis=2).min(axis=1)
        return d / cal.ood_reference

    def probabilities(self, scores: np.ndarray) -> np.ndarray:
        """(n, n_classes) probabilities of (n, n_classes) scores at the model's temperature."""
        t = self.calibration.temperature
        return softmax(scores, 1.0 if t is None else t)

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
        probs = self.probabilities(scores[None, :])[0]
        return TerrainPrediction(
            cls=self.classes[best],
            scores={c: float(s) for c, s in zip(self.classes, scores, strict=True)},
            confidence=float(probs[best]),
            n_keypoints=feats.n_keypoints,
            probabilities={c: float(v) for c, v in zip(self.classes, probs, strict=True)},
            calibrated=self.calibration.temperature is not None,
            ood_score=float(self.ood_scores(vec[None, :])[0]),
        )
