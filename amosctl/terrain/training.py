"""Training with an honest accuracy estimate.

SIFT runs once per image. The reported accuracy is out-of-fold: for each of ``cv_folds`` stratified folds
the vocabulary is fitted on the training part only, C and gamma are chosen by an inner cross-validated
grid search on the training part only, and the held-out part is predicted. So the figure includes the
cost of choosing the vocabulary and the hyper-parameters (nested CV) and is not flattered by either.
The shipped model is then fitted the same way on all images.

With ``groups`` (one recording session per group, see :mod:`amosctl.terrain.dataset`) both the outer and
the inner folds are group-aware (``StratifiedGroupKFold``): frames of one session are never split across
train and test, since neighbouring video frames are near-duplicates.

The out-of-fold decision scores also calibrate the model: the softmax temperature that makes them the
most likely probabilities of the true classes (:func:`~amosctl.terrain.classifier.fit_temperature`), so
the reported confidence is fitted on images the scoring model never saw. The out-of-distribution
reference (class centroids, the median distance to them) comes from the final model's training images.

With ``cv_folds = 0`` (``train-terrain --cv 0``, for a capture too small to split) there is no
cross-validation: C and gamma are the middle values of ``c_grid`` and ``gamma_grid`` (the upper middle of
an even-length grid; 10 and 1 / n_features by default, the prototype's C = 10 and gamma 'scale' of
docs/terrain.md#vocabulary-and-svm), and what that leaves out is said, not faked: ``cv_accuracy`` is
None, the confusion matrix and per-class figures are of the training images (``evaluation``), and no
temperature is fitted (the model loads with ``calibrated: false``; its out-of-distribution reference and
self-test are made as always).

gamma is searched as multiples of ``1 / n_features`` (what sklearn's ``gamma='scale'`` gives on
standardised features) and stored as a float, so the model does not depend on a private attribute.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass

import numpy as np
from sklearn.model_selection import GridSearchCV, StratifiedGroupKFold, StratifiedKFold
from sklearn.pipeline import Pipeline
from sklearn.preprocessing import StandardScaler
from sklearn.svm import SVC

from amosctl.terrain.classifier import (
    TerrainClassifier,
    centroid_calibration,
    feature_length,
    feature_vector,
    fit_temperature,
)
from amosctl.terrain.config import FeatureConfig, TrainingConfig
from amosctl.terrain.features import ImageFeatures, SiftExtractor
from amosctl.terrain.vocabulary import fit_vocabulary

Progress = Callable[[str, int, int], None]
"""``progress(stage, done, total)``; stages are ``"features"`` and ``"search"``."""


def _no_progress(stage: str, done: int, total: int) -> None:
    return None


@dataclass(frozen=True, slots=True)
class ClassMetrics:
    """Out-of-fold precision and recall of one class."""

    precision: float
    recall: float
    support: int


@dataclass(frozen=True, slots=True)
class TrainingReport:
    """What a training run measured; every accuracy here is out-of-fold unless named ``training_`` or
    ``evaluation`` says ``"training images"`` (no cross-validation)."""

    classes: list[str]
    cv_accuracy: float | None
    """Out-of-fold accuracy; None without cross-validation (``cv_folds = 0``)."""
    cv_fold_accuracies: list[float]
    confusion: list[list[int]]
    """Rows: true class, columns: predicted class, in ``classes`` order."""
    per_class: dict[str, ClassMetrics]
    training_accuracy: float
    """Accuracy of the final model on its own training images (optimistic by construction)."""
    best_c: float
    best_gamma: float
    n_images: int
    n_groups: int
    """Recording sessions the folds kept together (= n_images when no groups were given)."""
    images_per_class: dict[str, int]
    zero_keypoint_images: int
    feature_seconds: float
    fit_seconds: float
    temperature: float | None = None
    """Softmax temperature fitted on the out-of-fold scores (None: no cross-validation to fit it on)."""
    ood_reference: float | None = None
    """The median distance of the training images to their class centroid (standardised)."""
    evaluation: str = "out-of-fold"
    """What ``confusion`` and ``per_class`` were measured on: ``"out-of-fold"`` or ``"training images"``."""
    note: str | None = None
    """What the figures cannot tell (set without cross-validation), for the report and its table."""


NO_CV_NOTE = "no cross-validation: the training accuracy says nothing about new ground"
"""The report's note when ``cv_folds = 0``."""


def grid_middle(grid: Sequence[float]) -> float:
    """The value used without cross-validation: the middle of the sorted grid (upper middle if even)."""
    ordered = sorted(grid)
    return float(ordered[len(ordered) // 2])


def extract_features(
    images: Iterable[np.ndarray], config: FeatureConfig, total: int, progress: Progress = _no_progress
) -> list[ImageFeatures]:
    """SIFT features of every image, reporting progress per image."""
    extractor = SiftExtractor(config)
    out: list[ImageFeatures] = []
    progress("features", 0, total)
    for i, image in enumerate(images, start=1):
        out.append(extractor.extract(image))
        progress("features", i, total)
    return out


def _vectors(feats: Sequence[ImageFeatures], centres: np.ndarray, config: FeatureConfig) -> np.ndarray:
    return np.stack([feature_vector(f, centres, config) for f in feats])


def _folds(y: np.ndarray, groups: np.ndarray | None, n_splits: int, seed: int) -> list[tuple]:
    """Stratified (and, with groups, group-keeping) train/test index pairs."""
    if groups is None:
        splitter = StratifiedKFold(n_splits=n_splits, shuffle=True, random_state=seed)
        return list(splitter.split(np.zeros(len(y)), y))
    splitter = StratifiedGroupKFold(n_splits=n_splits, shuffle=True, random_state=seed)
    return list(splitter.split(np.zeros(len(y)), y, groups))


def _fit_one(
    feats: Sequence[ImageFeatures],
    y: np.ndarray,
    groups: np.ndarray | None,
    features: FeatureConfig,
    training: TrainingConfig,
) -> tuple[np.ndarray, Pipeline, float, float]:
    """Vocabulary + grid-searched SVM on one training set: (centres, pipeline, C, gamma). Without
    cross-validation (``cv_folds = 0``) C and gamma are the grids' middles (:func:`grid_middle`)."""
    centres = fit_vocabulary([f.descriptors for f in feats], training)
    X = _vectors(feats, centres, features)
    n_features = feature_length(centres.shape[0], features)
    gammas = [m / n_features for m in training.gamma_grid]
    if training.cv_folds == 0:
        c, gamma = grid_middle(training.c_grid), grid_middle(training.gamma_grid) / n_features
        fixed = Pipeline([("scale", StandardScaler()), ("svc", SVC(kernel="rbf", C=c, gamma=gamma))])
        return centres, fixed.fit(X, y), c, gamma
    pipe = Pipeline([("scale", StandardScaler()), ("svc", SVC(kernel="rbf"))])
    inner = _folds(y, groups, _max_splits(y, groups, training.cv_folds), training.seed)
    search = GridSearchCV(
        pipe,
        {"svc__C": list(training.c_grid), "svc__gamma": gammas},
        cv=inner,
        n_jobs=1,
        refit=True,
        error_score="raise",
    )
    search.fit(X, y)
    best = search.best_params_
    return centres, search.best_estimator_, float(best["svc__C"]), float(best["svc__gamma"])


def _max_splits(y: np.ndarray, groups: np.ndarray | None, wanted: int) -> int:
    """``wanted`` folds, or fewer when some class has fewer images (or groups) than that."""
    per_class = []
    for c in np.unique(y):
        members = y == c
        per_class.append(len(np.unique(groups[members])) if groups is not None else int(members.sum()))
    return max(2, min(wanted, *per_class))


def check_class_counts(counts: dict[str, int], training: TrainingConfig) -> None:
    """Raise ValueError when a class has too few images to train and cross-validate."""
    need = max(training.min_images_per_class, 2 * training.cv_folds)
    low = {c: n for c, n in counts.items() if n < need}
    if low:
        listed = ", ".join(f"{c}: {n}" for c, n in low.items())
        raise ValueError(
            f"too few images ({listed}); each class needs at least {need} "
            f"(min_images_per_class={training.min_images_per_class}, 2 x cv folds={2 * training.cv_folds})"
        )


def _group_array(groups: Sequence[str] | None, n: int) -> np.ndarray | None:
    """Groups as an array, or None when every image is its own group (plain stratified CV)."""
    if groups is None:
        return None
    g = np.asarray(list(groups))
    if len(g) != n:
        raise ValueError(f"{len(g)} groups for {n} images")
    return g if len(np.unique(g)) < n else None


def check_group_counts(y: np.ndarray, groups: np.ndarray, classes: Sequence[str], folds: int) -> None:
    """Raise ValueError when a class has fewer recording sessions (groups) than CV folds."""
    low = {}
    for i, c in enumerate(classes):
        n = len(np.unique(groups[y == i]))
        if n < folds:
            low[c] = n
    if low:
        listed = ", ".join(f"{c}: {n}" for c, n in low.items())
        raise ValueError(
            f"too few recording sessions (sub-folders) for {folds}-fold grouped cross-validation "
            f"({listed}); record more sessions or use fewer folds (--cv)"
        )


def train(
    feats: Sequence[ImageFeatures],
    labels: Sequence[int],
    classes: Sequence[str],
    features: FeatureConfig,
    training: TrainingConfig,
    progress: Progress = _no_progress,
    feature_seconds: float = 0.0,
    groups: Sequence[str] | None = None,
) -> tuple[TerrainClassifier, TrainingReport]:
    """Cross-validate (unless ``cv_folds = 0``), then fit the final classifier on everything. ``labels``
    index ``classes``; ``groups`` (optional, one per image) keeps each group's images on one side of every
    fold.

    Raises ValueError for too few images (or groups) per class or too few descriptors for the vocabulary.
    """
    y = np.asarray(labels, dtype=np.int64)
    g = _group_array(groups, len(y))
    n_classes = len(classes)
    counts = {c: int((y == i).sum()) for i, c in enumerate(classes)}
    check_class_counts(counts, training)
    if g is not None and training.cv_folds > 0:
        check_group_counts(y, g, classes, training.cv_folds)
    t0 = time.perf_counter()
    oof = np.full(y.shape, -1, dtype=np.int64)
    oof_scores = np.zeros((len(y), n_classes), dtype=np.float64)
    fold_acc: list[float] = []
    steps = training.cv_folds + 1
    progress("search", 0, steps)
    splits = _folds(y, g, training.cv_folds, training.seed) if training.cv_folds > 0 else []
    for k, (tr, te) in enumerate(splits, start=1):
        g_tr = g[tr] if g is not None else None
        centres, pipe, _, _ = _fit_one([feats[i] for i in tr], y[tr], g_tr, features, training)
        clf = TerrainClassifier(list(classes), features, centres, pipe)
        oof_scores[te] = clf.scores(_vectors([feats[i] for i in te], centres, features))
        pred = np.argmax(oof_scores[te], axis=1)
        oof[te] = pred
        fold_acc.append(float((pred == y[te]).mean()))
        progress("search", k, steps)
    centres, pipe, best_c, best_gamma = _fit_one(feats, y, g, features, training)
    temperature = fit_temperature(oof_scores, y) if splits else None
    X = _vectors(feats, centres, features)
    calibration = centroid_calibration(
        np.asarray(pipe.steps[0][1].transform(X), np.float64), y, n_classes, temperature, "training images"
    )
    final = TerrainClassifier(list(classes), features, centres, pipe, calibration)
    train_pred = np.argmax(final.scores(X), axis=1)
    progress("search", steps, steps)
    fit_seconds = time.perf_counter() - t0

    evaluated = oof if splits else train_pred
    confusion = np.zeros((n_classes, n_classes), dtype=np.int64)
    np.add.at(confusion, (y, evaluated), 1)
    per_class = {}
    for i, c in enumerate(classes):
        predicted = int(confusion[:, i].sum())
        actual = int(confusion[i, :].sum())
        per_class[c] = ClassMetrics(
            precision=float(confusion[i, i] / predicted) if predicted else 0.0,
            recall=float(confusion[i, i] / actual) if actual else 0.0,
            support=actual,
        )
    report = TrainingReport(
        classes=list(classes),
        cv_accuracy=float((oof == y).mean()) if splits else None,
        cv_fold_accuracies=fold_acc,
        confusion=confusion.tolist(),
        per_class=per_class,
        training_accuracy=float((train_pred == y).mean()),
        best_c=best_c,
        best_gamma=best_gamma,
        n_images=len(y),
        n_groups=len(np.unique(g)) if g is not None else len(y),
        images_per_class=counts,
        zero_keypoint_images=sum(1 for f in feats if f.n_keypoints == 0),
        feature_seconds=feature_seconds,
        fit_seconds=fit_seconds,
        temperature=temperature,
        ood_reference=calibration.ood_reference,
        evaluation="out-of-fold" if splits else "training images",
        note=None if splits else NO_CV_NOTE,
    )
    return final, report
