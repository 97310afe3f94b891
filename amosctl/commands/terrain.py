"""The terrain commands: ``train-terrain``, ``classify-terrain`` and ``terrain-capture``.

OpenCV, scikit-learn and skops are imported inside the commands so ``amosctl --help`` stays fast.
With ``--json`` the result goes to stdout as JSON and progress bars go to stderr.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import typer
from rich.console import Console
from rich.table import Table

from amosctl.errors import AmosError, ConfigError


def _load_terrain_config(path: Path | None) -> Any:
    from amosctl.terrain.config import TerrainConfig
    from amosctl.tomlconfig import load_model

    return load_model(TerrainConfig, path) if path is not None else TerrainConfig()


def _progress(console: Console) -> Any:
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    return Progress(
        TextColumn("{task.description:<22}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        console=console,
        transient=False,
    )


def train_terrain(
    data_dir: Path = typer.Argument(..., help="Folder with one sub-folder of images per class."),
    out: Path = typer.Option(Path("models/terrain.skops"), "--out", help="Model file to write (.skops)."),
    vocab: int | None = typer.Option(None, "--vocab", help="Visual words (default 200)."),
    cv: int | None = typer.Option(None, "--cv", help="Cross-validation folds (default 5)."),
    config: Path | None = typer.Option(
        None, "--config", help="TOML with [features] / [training] tables overriding the defaults."
    ),
    as_json: bool = typer.Option(False, "--json", help="Print the report as JSON."),
) -> None:
    """Train the terrain classifier (SIFT -> bag of words -> RBF SVM) on DATA_DIR and save it."""
    from amosctl.terrain import dataset, model_io, training
    from amosctl.terrain.config import TrainingConfig
    from amosctl.tomlconfig import validate

    cfg = _load_terrain_config(config)
    overrides = {"vocabulary_size": vocab, "cv_folds": cv}
    train_cfg = validate(
        TrainingConfig,
        {**cfg.training.model_dump(), **{k: v for k, v in overrides.items() if v is not None}},
        file=config,
        prefix="training",
    )
    if not out.name.endswith(model_io.MODEL_SUFFIX):
        raise ConfigError(f"model file must end in {model_io.MODEL_SUFFIX}", field="--out")
    out_console = Console()
    err = Console(stderr=True)
    show = err if as_json else out_console

    data = dataset.scan(data_dir, cfg.classes)
    if data.ignored_dirs:
        err.print(f"[yellow]ignored folders (not a class):[/yellow] {', '.join(data.ignored_dirs)}")
    try:
        training.check_class_counts(data.counts(), train_cfg)
    except ValueError as exc:
        raise AmosError(f"{data_dir}: {exc}") from None

    read = dataset.ReadResult()
    t0 = time.perf_counter()
    with _progress(show) as bars:
        tasks: dict[str, Any] = {}

        def report(stage: str, done: int, total: int) -> None:
            label = {"features": "SIFT features", "search": "CV + grid search"}[stage]
            if stage not in tasks:
                tasks[stage] = bars.add_task(label, total=total)
            bars.update(tasks[stage], completed=done, total=total)

        feats = training.extract_features(
            dataset.iter_images(data, read), cfg.features, len(data.files), report
        )
        feature_s = time.perf_counter() - t0
        report("features", len(data.files), len(data.files))  # skipped files count as done
        for path, why in read.unreadable:
            err.print(f"[yellow]skipped unreadable image[/yellow] {path}: {why}")
        counts = {c: read.labels.count(i) for i, c in enumerate(cfg.classes)}
        try:
            classifier, rep = training.train(
                feats, read.labels, cfg.classes, cfg.features, train_cfg, report, feature_s
            )
        except ValueError as exc:
            skipped = f" ({len(read.unreadable)} unreadable images skipped)" if read.unreadable else ""
            raise AmosError(f"{data_dir}: {exc}{skipped}") from None
    manifest = model_io.build_manifest(
        classifier,
        training_accuracy=rep.training_accuracy,
        cv_accuracy=rep.cv_accuracy,
        cv_folds=train_cfg.cv_folds,
        images_per_class=counts,
        data_hash=read.data_hash(),
    )
    manifest_file = model_io.save(classifier, manifest, out)

    result = {
        "model": str(out),
        "manifest": str(manifest_file),
        "classes": rep.classes,
        "images_per_class": rep.images_per_class,
        "unreadable": [{"image": str(p), "error": why} for p, why in read.unreadable],
        "cv_accuracy": rep.cv_accuracy,
        "cv_fold_accuracies": rep.cv_fold_accuracies,
        "cv_folds": train_cfg.cv_folds,
        "training_accuracy": rep.training_accuracy,
        "per_class": {
            c: {"precision": m.precision, "recall": m.recall, "support": m.support}
            for c, m in rep.per_class.items()
        },
        "confusion": rep.confusion,
        "vocabulary_size": train_cfg.vocabulary_size,
        "best_c": rep.best_c,
        "best_gamma": rep.best_gamma,
        "zero_keypoint_images": rep.zero_keypoint_images,
        "feature_seconds": rep.feature_seconds,
        "fit_seconds": rep.fit_seconds,
    }
    if as_json:
        typer.echo(json.dumps(result, indent=2))
        return
    _print_training(out_console, result)


def _print_training(console: Console, r: dict[str, Any]) -> None:
    classes = r["classes"]
    per = Table(title="per class (out-of-fold)")
    for col in ("class", "images", "precision", "recall"):
        per.add_column(col, justify="right" if col != "class" else "left")
    for c in classes:
        m = r["per_class"][c]
        per.add_row(c, str(r["images_per_class"][c]), f"{m['precision']:.3f}", f"{m['recall']:.3f}")
    console.print(per)
    conf = Table(title="confusion (rows: true, columns: predicted)")
    conf.add_column("true \\ predicted")
    for c in classes:
        conf.add_column(c, justify="right")
    for c, row in zip(classes, r["confusion"], strict=True):
        conf.add_row(c, *(str(v) for v in row))
    console.print(conf)
    folds = ", ".join(f"{a:.3f}" for a in r["cv_fold_accuracies"])
    console.print(f"cv_accuracy {r['cv_accuracy']:.3f} ({r['cv_folds']}-fold nested CV; folds {folds})")
    console.print(
        f"training_accuracy {r['training_accuracy']:.3f}  best_c {r['best_c']:g}"
        f"  best_gamma {r['best_gamma']:.4g}  vocabulary_size {r['vocabulary_size']}  zero_keypoint_images {r['zero_keypoint_images']}"
    )
    console.print(f"feature_seconds {r['feature_seconds']:.1f}  fit_seconds {r['fit_seconds']:.1f}")
    console.print(f"model {r['model']}  manifest {r['manifest']}")


def classify_terrain(
    images: list[Path] = typer.Argument(..., help="Image files to classify."),
    model: str = typer.Option("terrain", "--model", help="A shipped model name or a .skops path."),
    as_json: bool = typer.Option(False, "--json", help="Print a JSON list of {image, class, scores}."),
) -> None:
    """Classify terrain images with a trained model: class, confidence and the score of every class."""
    from amosctl.paths import resolve
    from amosctl.terrain import dataset, model_io

    path = resolve("models", model, suffix=model_io.MODEL_SUFFIX)
    classifier, _ = model_io.load_classifier(path)
    results: list[dict[str, Any]] = []
    for image in images:
        entry: dict[str, Any] = {"image": str(image)}
        try:
            pixels = dataset.read_image(image)
        except ValueError as exc:
            entry.update({"class": None, "scores": {}, "error": str(exc)})
        else:
            pred = classifier.predict(pixels)
            entry.update(
                {
                    "class": pred.cls,
                    "scores": pred.scores,
                    "confidence": pred.confidence,
                    "n_keypoints": pred.n_keypoints,
                }
            )
        results.append(entry)
    failed = [r for r in results if "error" in r]
    if as_json:
        typer.echo(json.dumps(results, indent=2))
    else:
        table = Table()
        for col in ("image", "class", "confidence", *classifier.classes):
            table.add_column(col, justify="left" if col in ("image", "class") else "right")
        for r in results:
            if "error" in r:
                table.add_row(r["image"], f"[red]{r['error']}[/red]", "", *([""] * len(classifier.classes)))
                continue
            scores = [f"{r['scores'][c]:+.2f}" for c in classifier.classes]
            table.add_row(r["image"], r["class"], f"{r['confidence']:.2f}", *scores)
        Console().print(table)
    if failed:
        raise AmosError(f"{len(failed)} of {len(results)} images could not be read")


def register(app: typer.Typer) -> None:
    """Add this module's commands to ``app``."""
    app.command("train-terrain")(train_terrain)
    app.command("classify-terrain")(classify_terrain)
