"""Terrain classifier figures: per-frame latency, accuracy on real photographs, training time.

    python benchmarks/bench_terrain.py latency            # median / p95 / p99 per frame, 160x120 and 320x240
    python benchmarks/bench_terrain.py photos             # scikit-image photos: nested CV + held-out crops
    python benchmarks/bench_terrain.py train-time         # 400 generated images, full train-terrain work
    python benchmarks/bench_terrain.py dataset DATA_DIR   # nested CV on a folder (e.g. captured frames)
    python benchmarks/bench_terrain.py holdout TRAIN_DIR TEST_DIR   # train on one folder, test on another
    python benchmarks/bench_terrain.py model-latency DATA_DIR [--model M]   # a saved model on a folder

Timings are wall clock on a shared machine; each report has the load average (``load_avg``, 1/5/15 min)
so noisy runs can be spotted.
The image generators are the test fixtures in ``tests/terrain/conftest.py`` (loaded by path).
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import time
from pathlib import Path
from types import ModuleType

import _report
import numpy as np

from amosctl.terrain.config import FeatureConfig, TrainingConfig
from amosctl.terrain.training import extract_features, train
from amosctl.terrain.worker import TerrainWorker

_FIXTURES = Path(__file__).resolve().parents[1] / "tests" / "terrain" / "conftest.py"


def _fixtures() -> ModuleType:
    spec = importlib.util.spec_from_file_location("terrain_fixtures", _FIXTURES)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _generated(
    fx: ModuleType, per_class: int, seed0: int, h: int, w: int
) -> tuple[list[np.ndarray], list[int]]:
    images, labels = [], []
    for i, c in enumerate(fx.CLASSES):
        for j in range(per_class):
            images.append(fx.make_texture(c, seed0 + 1000 * i + j, h, w))
            labels.append(i)
    return images, labels


def _photo_frames(fx: ModuleType, per_photo: int, h: int, w: int) -> list[np.ndarray]:
    from skimage import data

    out = []
    for k, name in enumerate(fx.PHOTO_CLASSES.values()):
        photo = getattr(data, name)()
        out += [fx.photo_crop(photo, 90_000 + 100 * k + j, (0, 512), h, w) for j in range(per_photo)]
    return out


def latency(args: argparse.Namespace) -> dict:
    """Train at each working size on generated images, then time predict() on fresh frames of that size
    (generated RGB frames and real photo crops), one thread, as the worker runs it."""
    from threadpoolctl import threadpool_limits

    fx = _fixtures()
    out = {}
    for w, h in ((160, 120), (320, 240)):
        feats_cfg = FeatureConfig(width_px=w, height_px=h)
        train_cfg = TrainingConfig(vocabulary_size=args.vocab, cv_folds=3)
        images, labels = _generated(fx, 40, 0, h, w)
        feats = extract_features(images, feats_cfg, len(images))
        clf, _ = train(feats, labels, fx.CLASSES, feats_cfg, train_cfg)
        frames, _ = _generated(fx, args.frames // 4, 50_000, h, w)
        frames += _photo_frames(fx, args.frames // 4, h, w)  # real textures: many more keypoints
        times = []
        with threadpool_limits(limits=1):
            for _ in range(args.repeats):
                for frame in frames:
                    t0 = time.perf_counter()
                    clf.predict(frame)
                    times.append(time.perf_counter() - t0)
        ms = np.array(times) * 1e3
        # the same through the worker thread: submit, wait, read latency_s as the loop would
        worker_ms = []
        with TerrainWorker(clf, rate_hz=1e6) as worker:
            for k, frame in enumerate(frames):
                worker.submit(frame, float(k))
                worker.wait_idle(5.0)
                label = worker.latest()
                if label is not None:
                    worker_ms.append(label.latency_s * 1e3)
        key = f"{w}x{h}"
        out[key] = {
            "frames": int(ms.size),
            **{f"{k}_ms": v for k, v in _report.percentiles(ms).items()},
            "max_ms": float(ms.max()),
            **{f"worker_{k}_ms": v for k, v in _report.percentiles(worker_ms).items()},
        }
    out["vocabulary_size"] = args.vocab
    out["load_avg"] = _report.load_average()
    return out


def model_latency(args: argparse.Namespace) -> dict:
    """predict() latency of a saved model on every image of a folder (e.g. the shipped model on
    captured simulator frames), one BLAS/OpenCV thread."""
    from threadpoolctl import threadpool_limits

    from amosctl.paths import resolve
    from amosctl.terrain import dataset as ds
    from amosctl.terrain import model_io

    clf, manifest = model_io.load_classifier(resolve("models", args.model, suffix=".skops"))
    data = ds.scan(args.data_dir, manifest.classes)
    images = [(ds.read_image(p), manifest.classes[y]) for p, y, _ in data.files]
    times, right = [], 0
    with threadpool_limits(limits=1):
        for image, truth in images:
            t0 = time.perf_counter()
            pred = clf.predict(image)
            times.append(time.perf_counter() - t0)
            right += pred.cls == truth
    ms = np.array(times) * 1e3
    return {
        "frames": len(images),
        "frame_shape": list(images[0][0].shape) if images else None,
        **{f"{k}_ms": v for k, v in _report.percentiles(ms).items()},
        "accuracy_on_folder": right / len(images) if images else None,
        "load_avg": _report.load_average(),
    }


def photos(args: argparse.Namespace) -> dict:
    """scikit-image brick/gravel/grass as hard/rough/vegetated. Train crops come from rows 0-255 and
    test crops from rows 256-511, so no test pixel was seen in training."""
    fx = _fixtures()
    feats_cfg = FeatureConfig()
    train_cfg = TrainingConfig(vocabulary_size=args.vocab, cv_folds=args.cv)
    tr_img, tr_y, classes = fx.photo_set(args.per_class, 0, (0, 256))
    te_img, te_y, _ = fx.photo_set(args.per_class // 2, 77_000, (256, 512))
    feats = extract_features(tr_img, feats_cfg, len(tr_img))
    clf, rep = train(feats, tr_y, classes, feats_cfg, train_cfg)
    pred = [clf.predict(im).cls for im in te_img]
    truth = [classes[y] for y in te_y]
    held = float(np.mean([p == t for p, t in zip(pred, truth, strict=True)]))
    confusion = {c: dict.fromkeys(classes, 0) for c in classes}
    for p, t in zip(pred, truth, strict=True):
        confusion[t][p] += 1
    return {
        "classes": classes,
        "train_crops": len(tr_img),
        "test_crops": len(te_img),
        "cv_accuracy_train_half": rep.cv_accuracy,
        "held_out_accuracy_other_half": held,
        "held_out_confusion": confusion,
        "best_c": rep.best_c,
        "best_gamma": rep.best_gamma,
        "vocabulary_size": args.vocab,
        "load_avg": _report.load_average(),
    }


def train_time(args: argparse.Namespace) -> dict:
    """Wall time of what ``train-terrain`` does for 400 images (100 per class, 160x120): SIFT, nested
    CV with grid search, final fit. Generating the images is not timed."""
    fx = _fixtures()
    images, labels = _generated(fx, 100, 0, 120, 160)
    feats_cfg = FeatureConfig()
    train_cfg = TrainingConfig(vocabulary_size=args.vocab, cv_folds=args.cv)
    t0 = time.perf_counter()
    feats = extract_features(images, feats_cfg, len(images))
    t1 = time.perf_counter()
    _, rep = train(feats, labels, fx.CLASSES, feats_cfg, train_cfg)
    t2 = time.perf_counter()
    return {
        "images": len(images),
        "feature_s": t1 - t0,
        "cv_search_fit_s": t2 - t1,
        "total_s": t2 - t0,
        "cv_accuracy": rep.cv_accuracy,
        "vocabulary_size": args.vocab,
        "cv_folds": args.cv,
        "load_avg": _report.load_average(),
    }


def dataset(args: argparse.Namespace) -> dict:
    """Nested CV accuracy on a data folder (the same numbers train-terrain prints, without saving)."""
    from amosctl.terrain import dataset as ds
    from amosctl.terrain.config import TerrainConfig

    cfg = TerrainConfig()
    data = ds.scan(args.data_dir, cfg.classes)
    read = ds.ReadResult()
    feats = extract_features(ds.iter_images(data, read), cfg.features, len(data.files))
    train_cfg = TrainingConfig(vocabulary_size=args.vocab, cv_folds=args.cv)
    _, rep = train(feats, read.labels, cfg.classes, cfg.features, train_cfg)
    return {
        "images_per_class": rep.images_per_class,
        "cv_accuracy": rep.cv_accuracy,
        "cv_fold_accuracies": rep.cv_fold_accuracies,
        "confusion": rep.confusion,
        "vocabulary_size": args.vocab,
        "load_avg": _report.load_average(),
    }


def holdout(args: argparse.Namespace) -> dict:
    """Train on one data folder, test on another (e.g. single-class worlds -> terrain-course frames).
    Classes with no test images are left out of the accuracy."""
    from amosctl.terrain import dataset as ds
    from amosctl.terrain.config import TerrainConfig

    cfg = TerrainConfig()
    data = ds.scan(args.train_dir, cfg.classes)
    read = ds.ReadResult()
    feats = extract_features(ds.iter_images(data, read), cfg.features, len(data.files))
    train_cfg = TrainingConfig(vocabulary_size=args.vocab, cv_folds=args.cv)
    clf, rep = train(feats, read.labels, cfg.classes, cfg.features, train_cfg, groups=read.groups)
    present = [c for c in cfg.classes if (Path(args.test_dir) / c).is_dir()]
    test = ds.scan(args.test_dir, present)
    confusion = {c: dict.fromkeys(cfg.classes, 0) for c in present}
    for path, label, _ in test.files:
        confusion[present[label]][clf.predict(ds.read_image(path)).cls] += 1
    n = sum(sum(row.values()) for row in confusion.values())
    right = sum(confusion[c][c] for c in present)
    return {
        "train_cv_accuracy": rep.cv_accuracy,
        "test_images": n,
        "test_accuracy": right / n if n else None,
        "test_confusion": confusion,
        "load_avg": _report.load_average(),
    }


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    sub = parser.add_subparsers(dest="what", required=True)
    p = sub.add_parser("latency")
    p.add_argument("--frames", type=int, default=100)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--vocab", type=int, default=200)
    p = sub.add_parser("photos")
    p.add_argument("--per-class", type=int, default=60)
    p.add_argument("--vocab", type=int, default=200)
    p.add_argument("--cv", type=int, default=5)
    p = sub.add_parser("train-time")
    p.add_argument("--vocab", type=int, default=200)
    p.add_argument("--cv", type=int, default=5)
    p = sub.add_parser("dataset")
    p.add_argument("data_dir", type=Path)
    p.add_argument("--vocab", type=int, default=200)
    p.add_argument("--cv", type=int, default=5)
    p = sub.add_parser("model-latency")
    p.add_argument("data_dir", type=Path)
    p.add_argument("--model", default="terrain")
    p = sub.add_parser("holdout")
    p.add_argument("train_dir", type=Path)
    p.add_argument("test_dir", type=Path)
    p.add_argument("--vocab", type=int, default=200)
    p.add_argument("--cv", type=int, default=5)
    args = parser.parse_args()
    fns = {
        "latency": latency,
        "photos": photos,
        "train-time": train_time,
        "dataset": dataset,
        "holdout": holdout,
        "model-latency": model_latency,
    }
    fn = fns[args.what]
    print(json.dumps(fn(args), indent=2))


if __name__ == "__main__":
    main()
