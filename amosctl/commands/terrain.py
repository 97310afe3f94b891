"""The terrain commands: ``train-terrain``, ``classify-terrain`` and ``terrain-capture``.

OpenCV, scikit-learn and skops are imported inside the commands so ``amosctl --help`` stays fast.
With ``--json`` the result goes to stdout as JSON and progress bars go to stderr.
"""

from __future__ import annotations

import dataclasses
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
        None, "--config", help="TOML file whose features and training tables override the defaults."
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
                feats, read.labels, cfg.classes, cfg.features, train_cfg, report, feature_s, read.groups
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
        "cv_groups": rep.n_groups,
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
    console.print(
        f"cv_accuracy {r['cv_accuracy']:.3f} ({r['cv_folds']}-fold nested CV over {r['cv_groups']} groups;"
        f" folds {folds})"
    )
    console.print(
        f"training_accuracy {r['training_accuracy']:.3f}  best_c {r['best_c']:g}"
        f"  best_gamma {r['best_gamma']:.4g}"
        f"  vocabulary_size {r['vocabulary_size']}  zero_keypoint_images {r['zero_keypoint_images']}"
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
        table.add_column("image", overflow="fold")
        table.add_column("class", overflow="fold")
        for col in ("confidence", *classifier.classes):
            table.add_column(col, justify="right", no_wrap=True)
        for r in results:
            if "error" in r:
                table.add_row(r["image"], f"[red]{r['error']}[/red]", "", *([""] * len(classifier.classes)))
                continue
            scores = [f"{r['scores'][c]:+.2f}" for c in classifier.classes]
            table.add_row(r["image"], r["class"], f"{r['confidence']:.2f}", *scores)
        Console().print(table)
    if failed:
        raise AmosError(f"{len(failed)} of {len(results)} images could not be read")


def _session_simulator(base: Any, world_name: str, plan: Any) -> Any:
    """A camera-equipped SimDriver for one capture session: ``base`` world with the plan's start and
    lamps, the plan's camera pitch and field of view, and the plan's seed."""
    from amosctl.drivers.sim import SimConfig, SimDriver
    from amosctl.drivers.sim.world import LightSource, Start

    session_world = base.model_copy(
        update={
            "name": base.name or world_name,
            "start": Start(x=plan.start_x, y=plan.start_y, yaw_deg=plan.start_yaw_deg),
            "lights": [*base.lights, *(LightSource(position=p) for p in plan.lamps)],
        }
    )
    sim_cfg = SimConfig.model_validate(
        {"camera": {"pitch_down_deg": plan.pitch_down_deg, "fovy_deg": plan.fovy_deg}}
    )
    return SimDriver(world=session_world, config=sim_cfg, camera=True, seed=plan.seed)


def terrain_capture(
    world: list[str] = typer.Option(
        ["flat", "loose", "rough", "vegetated"],
        "--world",
        help="World(s) to walk on, repeatable: a shipped name or a TOML path (e.g. terrain-course).",
    ),
    out: Path = typer.Option(..., "--out", help="Data folder to write: <class>/<session>/<step>.png."),
    per_class: int | None = typer.Option(None, "--per-class", help="Frames per class (default 100)."),
    seed: int | None = typer.Option(None, "--seed", help="Seed of all random draws (default 0)."),
    config: Path | None = typer.Option(
        None, "--config", help="TOML file whose capture table overrides the defaults."
    ),
    as_json: bool = typer.Option(False, "--json", help="Print the capture summary as JSON."),
) -> None:
    """Walk the simulated robot over each terrain class and save labelled camera frames for training."""
    # Every session starts at a random place and heading on a patch, with its own camera pitch and field
    # of view, extra lamps and camera exposure; the label is the terrain at the centre of the view.
    import cv2
    import numpy as np

    from amosctl.drivers.sim import TripodPattern, load_world
    from amosctl.robot import DEFAULT_STEP_S
    from amosctl.terrain import capture
    from amosctl.terrain.config import CaptureConfig
    from amosctl.tomlconfig import validate

    cfg = _load_terrain_config(config)
    overrides = {"frames_per_class": per_class, "seed": seed}
    cap = validate(
        CaptureConfig,
        {**cfg.capture.model_dump(), **{k: v for k, v in overrides.items() if v is not None}},
        file=config,
        prefix="capture",
    )
    classes = list(cfg.classes)
    if out.exists():
        from amosctl.terrain.dataset import IMAGE_SUFFIXES

        old = [
            p
            for c in classes
            if (out / c).is_dir()
            for p in (out / c).rglob("*")
            if p.suffix.lower() in IMAGE_SUFFIXES
        ]
        if old:
            raise AmosError(
                f"{out}: already holds {len(old)} images (e.g. {old[0]}); capture into a new or empty folder "
                "so sessions of different captures do not mix"
            )
    worlds = {w: load_world(w) for w in world}
    areas = [
        (capture.PatchArea(name, p.terrain, tuple(p.x), tuple(p.y)), p.top_z)
        for name, w in worlds.items()
        for p in w.patches
        if p.terrain in classes
    ]
    reachable = sorted({a.terrain for a, _ in areas}, key=classes.index)
    missing = [c for c in classes if c not in reachable]
    err = Console(stderr=True)
    if not areas:
        raise AmosError(f"no patch of the classes {', '.join(classes)} in the world(s) {', '.join(world)}")
    if missing:
        suggest = "flat" if missing[0] == "hard" else missing[0]
        err.print(
            f"[yellow]no patch of class {', '.join(missing)} in {', '.join(world)}: those folders stay "
            f"empty and train-terrain will refuse them; add e.g. --world {suggest}[/yellow]"
        )
    out.mkdir(parents=True, exist_ok=True)
    need = {c: cap.frames_per_class if c in reachable else 0 for c in classes}
    rng = np.random.default_rng(cap.seed)
    walk_pattern = TripodPattern()
    sessions: list[dict[str, Any]] = []
    show = err if as_json else Console()
    with _progress(show) as bars:
        task = bars.add_task("frames", total=sum(need.values()))
        for index in range(cap.max_sessions):
            open_classes = [c for c in reachable if need[c] > 0]
            if not open_classes:
                break
            target = max(open_classes, key=lambda c: need[c])
            candidates = [(a, z) for a, z in areas if a.terrain == target]
            area, ground_z = candidates[int(rng.integers(len(candidates)))]
            plan = capture.plan_session(index, area, cap, rng, DEFAULT_STEP_S, ground_z)
            driver = _session_simulator(worlds[area.world], area.world, plan)

            def save(label: str, step: int, rgb: np.ndarray, plan: capture.SessionPlan = plan) -> None:
                folder = out / label / plan.name
                folder.mkdir(parents=True, exist_ok=True)
                path = folder / f"{step:05d}.png"
                if not cv2.imwrite(str(path), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)):
                    raise AmosError(f"{path}: cannot write the frame")
                need[label] -= 1
                bars.advance(task)

            with driver:
                driver.open()
                driver.start()
                stand = driver.config.stand
                result = capture.record_session(
                    driver,
                    lambda t, stand=stand: walk_pattern.command(t, stand),
                    driver.step_s,
                    plan,
                    cap,
                    lambda c: need[c] > 0,
                    save,
                    classes,
                )
            entry = dataclasses.asdict(plan) | {
                "name": plan.name,
                "frames": result.frames,
                "steps": result.steps,
                "fell": result.fell,
            }
            sessions.append(entry)
    counts = {c: cap.frames_per_class - need[c] if c in reachable else 0 for c in classes}
    summary = {
        "out": str(out),
        "worlds": list(world),
        "frames_per_class": counts,
        "missing_classes": missing,
        "sessions": len(sessions),
        "capture": cap.model_dump(mode="json"),
    }
    (out / "capture.json").write_text(json.dumps(summary | {"session_plans": sessions}, indent=2) + "\n")
    short = [c for c in reachable if need[c] > 0]
    if as_json:
        typer.echo(json.dumps(summary, indent=2))
    else:
        table = Table(title=f"terrain-capture -> {out}")
        table.add_column("class")
        table.add_column("frames", justify="right")
        for c in classes:
            table.add_row(c, str(counts[c]))
        Console().print(table)
        Console().print(f"sessions {len(sessions)}; plans in {out / 'capture.json'}")
    if short:
        raise AmosError(
            f"only {', '.join(f'{c}: {counts[c]}' for c in short)} frames after {cap.max_sessions} "
            "sessions; raise capture.max_sessions or check the world's patches"
        )


def register(app: typer.Typer) -> None:
    """Add this module's commands to ``app``."""
    app.command("train-terrain")(train_terrain)
    app.command("classify-terrain")(classify_terrain)
    app.command("terrain-capture")(terrain_capture)
