"""Saving and loading terrain models safely: skops with its default trust, never pickle, plus a manifest.

A model is two files side by side:

* ``NAME.skops``: a skops archive of a plain dict holding only builtins, numpy arrays and scikit-learn's
  ``Pipeline(StandardScaler, SVC)``, all in skops' default trusted set. amosctl's own classes are never
  persisted; :class:`~amosctl.terrain.classifier.TerrainClassifier` is rebuilt in code on load.
* ``NAME.manifest.json``: what the model is (classes, vocabulary size, image size, accuracies, a hash of
  the training data, library versions) and the SHA-256 of the ``.skops`` file.

Loading refuses, with an :class:`~amosctl.errors.AmosError` that says why: a missing or malformed
manifest; a model file whose hash differs from the manifest's; anything that is not a skops archive
(a pickle or joblib file is never opened by an unpickler); any type outside skops' default trusted set
(checked with ``get_untrusted_types`` and refused, never passed back as ``trusted=`` - doing that runs
crafted ``os.system`` payloads, docs/terrain.md#safe-model-persistence); a file or an array inside it
over the size bounds, checked from the zip directory and each ``.npy`` header before anything is
allocated (docs/limits.md#model-files); a bundle whose content disagrees with the manifest or with itself
(classes, vocabulary, feature length, format version); and a model that does not prove it works: a
parameter that is not finite, a zero scale, a class that is not a terrain class, or a self-test (a
reference feature vector stored in the manifest at save time) that does not give its stored scores again.

The manifest's optional ``calibration`` (the softmax temperature fitted on out-of-fold scores, the class
centroids and the out-of-distribution reference distance, :class:`~amosctl.terrain.classifier.Calibration`)
is checked against the model's shape; a model saved before it existed loads as it did, with the
centroids derived from its support vectors and no temperature (its confidence says ``calibrated: false``).
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import io
import json
import math
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError
from sklearn.pipeline import Pipeline
from sklearn.preprocessing import StandardScaler
from sklearn.svm import SVC

from amosctl import __version__
from amosctl.errors import AmosError
from amosctl.limits import MAX_MODEL_ARRAY_BYTES, MAX_MODEL_FILE_BYTES, MAX_MODEL_TOTAL_BYTES
from amosctl.robot import TERRAIN_CLASSES
from amosctl.terrain.classifier import Calibration, TerrainClassifier, feature_length
from amosctl.terrain.config import FeatureConfig
from amosctl.terrain.features import DESCRIPTOR_DIM
from amosctl.tomlconfig import STRICT

MODEL_FORMAT = "amosctl-terrain/1"
"""Format tag stored in the bundle and the manifest; bumped when the feature vector changes."""
MODEL_SUFFIX = ".skops"
MANIFEST_SUFFIX = ".manifest.json"
_BUNDLE_KEYS = {"format", "classes", "features", "centres", "svm", "manifest"}
MAX_ZIP_MEMBERS = 1000
"""Most members of a model archive (the shipped one has 17: a schema and one .npy per array)."""
MAX_NPY_HEADER_BYTES = 10_000
"""Longest .npy header read (NumPy's own default bound for its header parser)."""
SELF_TEST_TOLERANCE = 1e-6
"""How closely the self-test's scores must match the stored ones (absolute and relative)."""
SELF_TEST_SEED = 20130
"""Seed of the synthetic image whose feature vector is a model's self-test reference."""


class SelfTest(BaseModel):
    """A model's proof that it works: a feature vector and the scores the model gave it when saved."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    vector: list[float] = Field(max_length=100_000, description="reference feature vector")
    scores: list[float] = Field(max_length=64, description="the model's scores of it, in class order")


class CalibrationRecord(BaseModel):
    """How a model turns scores into probabilities and vectors into an out-of-distribution score."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    temperature: float | None = Field(
        None, gt=0.0, description="softmax temperature fitted on the out-of-fold scores; null: not fitted"
    )
    centroids: list[list[float]] = Field(
        max_length=64, description="class centroids in the scaler's standardised space, in class order"
    )
    ood_reference: float = Field(
        gt=0.0, description="median distance of the training images to their class centroid"
    )

    def to_calibration(self) -> Calibration:
        return Calibration(
            self.temperature, np.asarray(self.centroids, np.float64), self.ood_reference, "training images"
        )

    @classmethod
    def of(cls, calibration: Calibration) -> CalibrationRecord:
        return cls(
            temperature=calibration.temperature,
            centroids=[[float(v) for v in row] for row in calibration.centroids],
            ood_reference=calibration.ood_reference,
        )


class ModelManifest(BaseModel):
    """The side-car description of a model file; also embedded in the model itself."""

    model_config = STRICT

    format: str = Field(description="Model format tag")
    classes: list[str] = Field(min_length=2, description="Class names in score order")
    vocabulary_size: int = Field(ge=2, description="Visual words (count)")
    image_size: tuple[int, int] = Field(description="Working image (width, height) in px")
    training_accuracy: float = Field(ge=0.0, le=1.0, description="Accuracy on the training images")
    cv_accuracy: float | None = Field(
        ge=0.0, le=1.0, description="Out-of-fold (nested CV) accuracy; null: trained without CV"
    )
    cv_folds: int = Field(ge=0, description="Folds of the cross-validation, 0 for none (count)")
    n_images: int = Field(ge=1, description="Training images (count)")
    images_per_class: dict[str, int] = Field(description="Training images per class (count)")
    data_hash: str = Field(description="SHA-256 over the training images' relative paths and bytes")
    amosctl_version: str
    sklearn_version: str
    skops_version: str
    opencv_version: str
    created_utc: str
    model_sha256: str = Field("", description="SHA-256 of the .skops file (side-car manifest only)")
    self_test: SelfTest | None = Field(
        None, description="reference vector and scores; a model without one is refused on load"
    )
    calibration: CalibrationRecord | None = Field(
        None, description="temperature and centroids; null in models saved before they existed"
    )


def manifest_path(model_path: str | Path) -> Path:
    """``models/terrain.skops`` -> ``models/terrain.manifest.json``."""
    p = Path(model_path)
    stem = p.name[: -len(MODEL_SUFFIX)] if p.name.endswith(MODEL_SUFFIX) else p.name
    return p.with_name(stem + MANIFEST_SUFFIX)


def file_sha256(path: str | Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def library_versions() -> dict[str, str]:
    import cv2
    import sklearn
    import skops

    return {
        "amosctl_version": __version__,
        "sklearn_version": sklearn.__version__,
        "skops_version": skops.__version__,
        "opencv_version": cv2.__version__,
    }


def build_manifest(
    classifier: TerrainClassifier,
    *,
    training_accuracy: float,
    cv_accuracy: float | None,
    cv_folds: int,
    images_per_class: dict[str, int],
    data_hash: str,
) -> ModelManifest:
    """The manifest of a freshly trained classifier (``model_sha256`` is filled in by :func:`save`),
    with its self-test reference (:func:`self_test_reference`)."""
    fc = classifier.feature_config
    return ModelManifest(
        format=MODEL_FORMAT,
        classes=list(classifier.classes),
        vocabulary_size=classifier.vocabulary_size,
        image_size=(fc.width_px, fc.height_px),
        training_accuracy=training_accuracy,
        cv_accuracy=cv_accuracy,
        cv_folds=cv_folds,
        n_images=sum(images_per_class.values()),
        images_per_class=dict(images_per_class),
        data_hash=data_hash,
        created_utc=_dt.datetime.now(_dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
        self_test=self_test_reference(classifier),
        calibration=CalibrationRecord.of(classifier.calibration)
        if classifier.calibration.ood_basis == "training images"
        else None,
        **library_versions(),
    )


def self_test_reference(classifier: TerrainClassifier) -> SelfTest:
    """The feature vector of a seeded synthetic image (a real point of the model's input space, with
    keypoints, words and sizes) and the scores the classifier gives it now; stored in the manifest so a
    loaded model can show it still computes the same thing (:func:`load_classifier`)."""
    fc = classifier.feature_config
    image = np.random.default_rng(SELF_TEST_SEED).integers(0, 256, (fc.height_px, fc.width_px, 3), np.uint8)
    vector = classifier.vector(image).astype(np.float64)
    scores = classifier.scores(vector[None, :])[0]
    if not (np.isfinite(vector).all() and np.isfinite(scores).all()):
        raise AmosError("the trained classifier gives non-finite scores; refusing to save it")
    return SelfTest(vector=[float(v) for v in vector], scores=[float(v) for v in scores])


def save(
    classifier: TerrainClassifier, manifest: ModelManifest, path: str | Path, *, force: bool = False
) -> Path:
    """Write ``path`` (.skops) and its manifest; returns the manifest path.

    Both go through :mod:`amosctl.outputs`: an existing model (or manifest) is replaced only when amosctl
    wrote it, or with ``force``; each is written to an exclusive temporary file and renamed, the model
    first, so an interrupted save leaves the old pair or a pair whose hashes disagree (refused on load),
    never half a file. A failure leaves no temporary file behind."""
    import os

    import skops.io as sio

    from amosctl.outputs import (
        TERRAIN_MANIFEST,
        TERRAIN_MODEL,
        check_output,
        exclusive_temp,
        inode_of,
        replace_atomically,
        write_output,
    )

    p = Path(path)
    if not p.name.endswith(MODEL_SUFFIX):
        raise AmosError(f"{p}: a terrain model file must end in {MODEL_SUFFIX}")
    check_output(p, TERRAIN_MODEL, force=force, option="--out")
    embedded = manifest.model_copy(update={"model_sha256": ""})
    bundle: dict[str, Any] = {
        "format": MODEL_FORMAT,
        "classes": list(classifier.classes),
        "features": classifier.feature_config.model_dump(mode="json"),
        "centres": np.ascontiguousarray(classifier.centres, dtype=np.float32),
        "svm": classifier.svm,
        "manifest": embedded.model_dump(mode="json"),
    }
    tmp: Path | None = None
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = exclusive_temp(p)
        identity = inode_of(fd)
        with open(fd, "wb") as fh:
            sio.dump(bundle, fh)
            fh.flush()
            os.fsync(fh.fileno())  # the model is worth an fsync: it took minutes to train
        side = manifest.model_copy(update={"model_sha256": file_sha256(tmp)})
        text = json.dumps(side.model_dump(mode="json"), indent=2) + "\n"
        mpath = manifest_path(p)
        check_output(mpath, TERRAIN_MANIFEST, force=force, option="--out (its manifest)")
        replace_atomically(tmp, p, expected_inode=identity)
        tmp = None
        write_output(mpath, text.encode("utf-8"), TERRAIN_MANIFEST, force=True)
    except OSError as exc:
        raise AmosError(f"{p}: cannot write the model: {exc.strerror or exc}") from None
    finally:
        if tmp is not None:
            tmp.unlink(missing_ok=True)
    return mpath


def read_manifest(path: str | Path) -> ModelManifest:
    """The validated side-car manifest of model ``path``."""
    mpath = manifest_path(path)
    try:
        data = json.loads(mpath.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise AmosError(
            f"{mpath}: manifest not found; a terrain model is refused without its manifest"
        ) from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise AmosError(f"{mpath}: not a valid manifest: {exc}") from None
    try:
        return ModelManifest.model_validate(data)
    except ValidationError as exc:
        err = exc.errors()[0]
        key = ".".join(str(x) for x in err.get("loc", ()))
        raise AmosError(f"{mpath}: {key}: {err.get('msg', 'invalid')}") from None


def load_classifier(path: str | Path) -> tuple[TerrainClassifier, ModelManifest]:
    """Load a model written by :func:`save`, refusing anything else (see the module docstring)."""
    import skops.io as sio
    from skops.io.exceptions import UntrustedTypesFoundException

    p = Path(path)
    if not p.is_file():
        raise AmosError(f"{p}: terrain model not found")
    if p.stat().st_size > MAX_MODEL_FILE_BYTES:
        raise AmosError(f"{p}: refused: file over {MAX_MODEL_FILE_BYTES} bytes (docs/limits.md#model-files)")
    manifest = read_manifest(p)
    if manifest.format != MODEL_FORMAT:
        raise AmosError(f"{p}: model format {manifest.format!r} is not supported (need {MODEL_FORMAT!r})")
    if file_sha256(p) != manifest.model_sha256:
        raise AmosError(
            f"{p}: the file does not match its manifest ({manifest_path(p).name}: SHA-256 differs); "
            "it was changed or replaced after training - retrain with `amosctl train-terrain`"
        )
    if not zipfile.is_zipfile(p):
        raise AmosError(f"{p}: not a skops archive (pickle/joblib model files are never loaded)")
    check_archive(p)
    try:
        untrusted = sio.get_untrusted_types(file=p)
    except Exception as exc:  # noqa: BLE001 - a damaged archive: skops raises many kinds
        raise AmosError(f"{p}: not a readable skops archive: {exc}") from None
    if untrusted:
        raise AmosError(
            f"{p}: refused: the file contains types outside the trusted set: {', '.join(untrusted)}"
        )
    try:
        bundle = sio.load(p)  # default trust only; never trusted=get_untrusted_types(...)
    except UntrustedTypesFoundException as exc:
        raise AmosError(f"{p}: refused: {exc}") from None
    except Exception as exc:  # noqa: BLE001 - as above: any failure to load is a refused model file
        raise AmosError(f"{p}: cannot load the model: {exc}") from None
    classifier = _check_bundle(bundle, manifest, p)
    _check_parameters(classifier, p)
    _self_test(classifier, manifest, p)
    return classifier, manifest


def check_archive(p: Path) -> None:
    """Refuse an archive whose members or arrays would be too large to load, from the zip directory and
    each ``.npy`` member's header alone (a few KB read): NumPy allocates the whole array a header
    declares before it reads the data, so a 4 GB vocabulary in a 4 MB file once cost 8.2 GB of memory
    (docs/limits.md#model-files)."""
    from numpy.lib import format as npy

    def bad(why: str) -> AmosError:
        return AmosError(f"{p}: refused: {why} (docs/limits.md#model-files)")

    try:
        with zipfile.ZipFile(p) as archive:
            members = archive.infolist()
            if len(members) > MAX_ZIP_MEMBERS:
                raise bad(f"{len(members)} archive members (at most {MAX_ZIP_MEMBERS})")
            if sum(m.file_size for m in members) > MAX_MODEL_TOTAL_BYTES:
                raise bad(f"the archive unpacks to over {MAX_MODEL_TOTAL_BYTES} bytes")
            total = 0
            for member in members:
                if not member.filename.endswith(".npy"):
                    continue
                with archive.open(member) as fh:
                    head = io.BytesIO(fh.read(MAX_NPY_HEADER_BYTES + 16))
                version = npy.read_magic(head)
                if version == (1, 0):
                    shape, _, dtype = npy.read_array_header_1_0(head, max_header_size=MAX_NPY_HEADER_BYTES)
                else:
                    shape, _, dtype = npy.read_array_header_2_0(head, max_header_size=MAX_NPY_HEADER_BYTES)
                if dtype.hasobject:
                    raise bad(f"{member.filename}: an object array")
                nbytes = math.prod(int(n) for n in shape) * dtype.itemsize
                if nbytes > MAX_MODEL_ARRAY_BYTES:
                    raise bad(f"{member.filename}: array {shape} {dtype} of {nbytes} bytes is over the "
                              f"{MAX_MODEL_ARRAY_BYTES} byte cap")  # fmt: skip
                if nbytes > member.file_size:
                    raise bad(f"{member.filename}: declares {nbytes} bytes but holds {member.file_size}")
                total += nbytes
            if total > MAX_MODEL_TOTAL_BYTES:
                raise bad(f"arrays of {total} bytes in all, over the {MAX_MODEL_TOTAL_BYTES} byte cap")
    except AmosError:
        raise
    except Exception as exc:  # noqa: BLE001 - a damaged archive or .npy header: zipfile/NumPy raise many kinds
        raise AmosError(f"{p}: not a readable skops archive: {exc}") from None


def _check_parameters(classifier: TerrainClassifier, p: Path) -> None:
    """Every numeric parameter finite, every scale nonzero, every class a terrain class: a NaN intercept
    otherwise makes every score NaN (printed as invalid JSON, and the argmax of NaNs picks a gait on every
    frame) and a zero scale divides by zero."""

    def bad(why: str) -> AmosError:
        return AmosError(f"{p}: refused: {why}")

    unknown = [c for c in classifier.classes if c not in TERRAIN_CLASSES]
    if unknown or len(set(classifier.classes)) != len(classifier.classes):
        allowed = ", ".join(TERRAIN_CLASSES)
        raise bad(f"classes {classifier.classes} must be distinct terrain classes ({allowed})")
    scaler, svc = classifier.svm.steps[0][1], classifier.svm.steps[1][1]
    for name, step in (("scaler", scaler), ("SVM", svc)):
        for attr, value in vars(step).items():
            if isinstance(value, np.ndarray) and value.dtype.kind in "biuf" and not np.isfinite(value).all():
                raise bad(f"the {name}'s {attr.strip('_')} is not finite")
            if isinstance(value, float) and not math.isfinite(value):
                raise bad(f"the {name}'s {attr.strip('_')} is not finite")
    scale = getattr(scaler, "scale_", None)
    if scale is not None and not (np.asarray(scale) > 0).all():
        raise bad("the scaler has a zero or negative scale")
    gamma = getattr(svc, "_gamma", None)
    if not isinstance(gamma, float | np.floating) or not gamma > 0:
        raise bad(f"the SVM's gamma {gamma!r} is not a positive number")


def _self_test(classifier: TerrainClassifier, manifest: ModelManifest, p: Path) -> None:
    """The stored reference vector must give the stored scores again: what the model computes now is
    what it computed when it was saved (no parameter changed, the libraries agree)."""
    ref = manifest.self_test
    if ref is None:
        raise AmosError(
            f"{p}: refused: the manifest has no self_test reference (models saved by this amosctl have one); "
            "retrain with `amosctl train-terrain`"
        )
    n_features = feature_length(manifest.vocabulary_size, classifier.feature_config)
    if len(ref.vector) != n_features or len(ref.scores) != len(classifier.classes):
        raise AmosError(f"{p}: refused: the self-test reference does not fit the model's shape")
    try:
        got = classifier.scores(np.asarray(ref.vector, dtype=np.float64)[None, :])[0]
    except Exception as exc:  # noqa: BLE001 - any failure of the SVM here is a refused model
        raise AmosError(f"{p}: refused: the self-test failed: {type(exc).__name__}: {exc}") from None
    want = np.asarray(ref.scores)
    if not np.allclose(got, want, rtol=SELF_TEST_TOLERANCE, atol=SELF_TEST_TOLERANCE):
        worst = float(np.max(np.abs(got - want))) if np.isfinite(got).all() else float("nan")
        raise AmosError(
            f"{p}: refused: the self-test gives other scores than when the model was saved "
            f"(max difference {worst:.3g}, allowed {SELF_TEST_TOLERANCE})"
        )


def _check_bundle(bundle: Any, manifest: ModelManifest, p: Path) -> TerrainClassifier:
    def bad(why: str) -> AmosError:
        return AmosError(f"{p}: refused: {why}")

    if not isinstance(bundle, dict) or set(bundle) != _BUNDLE_KEYS:
        keys = sorted(bundle) if isinstance(bundle, dict) else type(bundle).__name__
        raise bad(f"unexpected content {keys} (need {sorted(_BUNDLE_KEYS)})")
    if bundle["format"] != MODEL_FORMAT:
        raise bad(f"format {bundle['format']!r} != {MODEL_FORMAT!r}")
    classes = bundle["classes"]
    if not isinstance(classes, list) or classes != manifest.classes:
        raise bad(f"classes {classes!r} differ from the manifest's {manifest.classes!r}")
    try:
        embedded = ModelManifest.model_validate(bundle["manifest"])
        features = FeatureConfig.model_validate(bundle["features"])
    except ValidationError as exc:
        raise bad(f"invalid embedded description: {exc.errors()[0].get('msg')}") from None
    if embedded != manifest.model_copy(update={"model_sha256": ""}):
        raise bad("the embedded manifest differs from the side-car manifest")
    if (features.width_px, features.height_px) != tuple(manifest.image_size):
        raise bad("image size differs from the manifest")
    centres = bundle["centres"]
    if (
        not isinstance(centres, np.ndarray)
        or centres.dtype != np.float32
        or centres.shape != (manifest.vocabulary_size, DESCRIPTOR_DIM)
        or not np.isfinite(centres).all()
    ):
        raise bad(f"vocabulary is not a finite float32 ({manifest.vocabulary_size}, {DESCRIPTOR_DIM}) array")
    svm = bundle["svm"]
    if (
        not isinstance(svm, Pipeline)
        or len(svm.steps) != 2
        or not isinstance(svm.steps[0][1], StandardScaler)
        or not isinstance(svm.steps[1][1], SVC)
    ):
        raise bad("the classifier is not a Pipeline(StandardScaler, SVC)")
    svc: SVC = svm.steps[1][1]
    n_features = feature_length(manifest.vocabulary_size, features)
    if getattr(svm.steps[0][1], "n_features_in_", None) != n_features:
        raise bad(f"the scaler does not take {n_features} features")
    if list(getattr(svc, "classes_", [])) != list(range(len(classes))):
        raise bad(f"the SVM's classes do not match the {len(classes)} class names")
    calibration = None
    if manifest.calibration is not None:
        calibration = manifest.calibration.to_calibration()
        if calibration.centroids.shape != (len(classes), n_features):
            raise bad(f"the calibration's centroids are not ({len(classes)}, {n_features})")
    return TerrainClassifier(list(classes), features, centres, svm, calibration)
