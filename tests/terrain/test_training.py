"""Training reaches a cross-validated accuracy, reports consistent metrics, and classifies edge images."""

from __future__ import annotations

import numpy as np
import pytest

from amosctl.robot import TERRAIN_CLASSES
from amosctl.terrain.config import FeatureConfig, TrainingConfig
from amosctl.terrain.training import check_class_counts, extract_features, train
from amosctl.terrain.vocabulary import encode

CLASSES = list(TERRAIN_CLASSES)


def test_generated_set_cross_validates_above_90_percent(trained):
    _, report = trained
    assert report.cv_accuracy >= 0.9
    assert len(report.cv_fold_accuracies) == 3


def test_report_metrics_agree_with_the_confusion_matrix(trained):
    _, report = trained
    conf = np.array(report.confusion)
    assert conf.sum() == report.n_images == 80
    assert conf.trace() / conf.sum() == pytest.approx(report.cv_accuracy)
    for i, c in enumerate(CLASSES):
        assert conf[i].sum() == report.per_class[c].support == 20
        assert report.per_class[c].recall == pytest.approx(conf[i, i] / conf[i].sum())
    assert report.best_c in (1.0, 10.0)


def test_fresh_images_are_classified(trained, texture):
    clf, _ = trained
    right = sum(clf.predict(texture(c, 90_000 + k)).cls == c for c in CLASSES for k in range(5))
    assert right >= 18  # of 20


@pytest.mark.parametrize(
    "image",
    [
        np.zeros((120, 160, 3), np.uint8),
        np.full((120, 160), 255, np.uint8),
        np.array([[[7, 8, 9]]], np.uint8),
        np.array([[0.3]]),
        np.zeros((480, 640, 4), np.uint8),
    ],
    ids=["black", "white", "one-pixel-rgb", "one-pixel-float", "rgba-vga"],
)
def test_blank_and_tiny_images_are_classified(trained, image):
    clf, _ = trained
    pred = clf.predict(image)
    assert pred.cls in CLASSES
    assert pred.n_keypoints == 0
    assert set(pred.scores) == set(CLASSES)
    assert pred.cls == max(pred.scores, key=pred.scores.get)
    assert 0.0 <= pred.confidence <= 1.0


def test_featureless_images_get_one_consistent_class(trained):
    clf, _ = trained
    a = clf.predict(np.zeros((120, 160), np.uint8))
    b = clf.predict(np.full((1, 1), 200, np.uint8))
    assert a.cls == b.cls  # both map to the same all-zero feature vector
    assert a.scores == b.scores


def test_encode_matches_brute_force_nearest_centre():
    rng = np.random.default_rng(1)
    centres = rng.normal(size=(7, 128)).astype(np.float32)
    desc = rng.normal(size=(50, 128)).astype(np.float32)
    nearest = np.argmin(((desc[:, None, :] - centres[None]) ** 2).sum(-1), axis=1)
    expected = np.bincount(nearest, minlength=7) / 50
    np.testing.assert_allclose(encode(desc, centres), expected, rtol=1e-6)
    assert encode(np.zeros((0, 128), np.float32), centres).tolist() == [0.0] * 7


def test_too_few_images_are_refused():
    cfg = TrainingConfig(cv_folds=3, min_images_per_class=6)
    check_class_counts({"a": 6, "b": 9}, cfg)
    with pytest.raises(ValueError, match="a: 5"):
        check_class_counts({"a": 5, "b": 9}, cfg)


def test_vocabulary_larger_than_the_descriptors_is_refused(texture):
    cfg = FeatureConfig()
    images = [np.zeros((120, 160), np.uint8)] * 12 + [texture("rough", k) for k in range(12)]
    feats = extract_features(images, cfg, len(images))
    with pytest.raises(ValueError, match="fewer than the 2000 words"):
        train(
            feats,
            [0] * 12 + [1] * 12,
            ["hard", "rough"],
            cfg,
            TrainingConfig(vocabulary_size=2000, cv_folds=2, min_images_per_class=4),
        )


def test_two_class_model_scores_both_classes(texture):
    cfg = FeatureConfig()
    images = [texture("hard", k) for k in range(8)] + [texture("vegetated", k) for k in range(8)]
    feats = extract_features(images, cfg, len(images))
    tcfg = TrainingConfig(
        vocabulary_size=20, cv_folds=2, min_images_per_class=4, c_grid=[10.0], gamma_grid=[1.0]
    )
    clf, report = train(feats, [0] * 8 + [1] * 8, ["hard", "vegetated"], cfg, tcfg)
    assert report.cv_accuracy >= 0.85
    pred = clf.predict(texture("vegetated", 99))
    assert pred.cls == "vegetated"
    assert pred.scores["vegetated"] == pytest.approx(-pred.scores["hard"])


@pytest.mark.slow
def test_real_photographs_train_and_test_on_separate_halves(photos):
    """scikit-image brick/gravel/grass: train on crops of the top half, test on the bottom half."""
    cfg = FeatureConfig()
    tcfg = TrainingConfig(
        vocabulary_size=60, cv_folds=3, c_grid=[1.0, 10.0], gamma_grid=[0.5, 2.0], kmeans_n_init=1
    )
    tr_img, tr_y, classes = photos(15, 0, (0, 256))
    te_img, te_y, _ = photos(8, 5000, (256, 512))
    feats = extract_features(tr_img, cfg, len(tr_img))
    clf, report = train(feats, tr_y, classes, cfg, tcfg)
    assert report.cv_accuracy >= 0.9
    held = np.mean([clf.predict(im).cls == classes[y] for im, y in zip(te_img, te_y, strict=True)])
    assert held >= 0.85


def test_grouped_folds_never_split_a_session():
    from amosctl.terrain.training import _folds

    y = np.repeat([0, 1, 2], 20)
    groups = np.array([f"{c}-s{k // 4}" for c, k in zip(y, range(60), strict=True)])  # 5 sessions/class
    for tr, te in _folds(y, groups, 3, seed=0):
        assert not set(groups[tr]) & set(groups[te])
        assert set(y[te]) == {0, 1, 2}


@pytest.mark.slow
def test_grouped_training_reports_groups_and_refuses_too_few_sessions(texture_set, small_features):
    images, labels = texture_set(8, 300)
    feats = extract_features(images, small_features, len(images))
    tcfg = TrainingConfig(
        vocabulary_size=20, cv_folds=2, min_images_per_class=4, c_grid=[10.0], gamma_grid=[1.0]
    )
    groups = [f"{y}-{k % 4 // 2}" for k, y in enumerate(labels)]  # 2 sessions of 4 frames per class
    _, report = train(feats, labels, CLASSES, small_features, tcfg, groups=groups)
    assert report.n_groups == 8
    assert report.cv_accuracy >= 0.8
    one_session = [str(y) for y in labels]
    with pytest.raises(ValueError, match="too few recording sessions"):
        train(feats, labels, CLASSES, small_features, tcfg, groups=one_session)


def test_darker_and_rotated_views_keep_their_class(trained, texture):
    """SIFT is gain- and rotation-invariant (docs/terrain.md#rotation-illumination-and-scale): half exposure
    or a 30 degree roll of the camera must not change the class of fresh images."""
    import cv2

    clf, _ = trained
    right = total = 0
    for c in CLASSES:
        for k in range(4):
            img = texture(c, 80_000 + k)
            dark = (img.astype(np.float32) * 0.5).astype(np.uint8)
            rot = cv2.getRotationMatrix2D((80, 60), 30, 1.0)
            turned = cv2.warpAffine(img, rot, (160, 120), borderMode=cv2.BORDER_REFLECT)
            for view in (dark, turned):
                right += clf.predict(view).cls == c
                total += 1
    assert right / total >= 0.85
