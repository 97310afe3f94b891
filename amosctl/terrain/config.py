"""Every tunable number of the terrain classifier, once, with its default, unit and meaning.

The defaults follow the measurements in docs/terrain.md: keypoint SIFT
capped at 300 keypoints on a 160 x 120 working image (about 8 ms per frame on a 2-core CPU), a vocabulary
of 100-200 words, an RBF SVM whose C and gamma are chosen by cross-validation, and a worker that runs at a
few hertz off the 27 Hz control loop, smoothed by an M-of-N vote before the gait changes.
"""

from __future__ import annotations

from typing import Self

from pydantic import BaseModel, Field, model_validator

from amosctl.robot import TERRAIN_CLASSES
from amosctl.tomlconfig import STRICT


class FeatureConfig(BaseModel):
    """How one image becomes SIFT descriptors."""

    model_config = STRICT

    width_px: int = Field(160, ge=16, le=1280, description="Working image width (px); images are resized")
    height_px: int = Field(120, ge=16, le=960, description="Working image height (px); images are resized")
    max_keypoints: int = Field(
        300, ge=10, le=5000, description="SIFT keypoints kept per image, strongest first (count)"
    )
    contrast_threshold: float = Field(
        0.04, gt=0.0, le=0.5, description="SIFT contrast threshold (OpenCV's default 0.04; unitless)"
    )
    size_bins: int = Field(
        8,
        ge=0,
        le=32,
        description="Bins of the keypoint-size histogram, which keeps grain scale (loose vs rough); 0 = off",
    )
    size_min_px: float = Field(
        1.5, gt=0.0, le=100.0, description="Smallest keypoint diameter of the size histogram (px)"
    )
    size_max_px: float = Field(
        48.0, gt=0.0, le=400.0, description="Largest keypoint diameter of the size histogram (px)"
    )

    @model_validator(mode="after")
    def _sizes_ordered(self) -> Self:
        if self.size_max_px <= self.size_min_px:
            raise ValueError("size_max_px must be greater than size_min_px")
        return self


class TrainingConfig(BaseModel):
    """Vocabulary, SVM grid and cross-validation."""

    model_config = STRICT

    vocabulary_size: int = Field(200, ge=2, le=2000, description="Visual words in the vocabulary (count)")
    descriptors_per_image: int = Field(
        150, ge=10, le=5000, description="Descriptors sampled per image to fit the vocabulary (count)"
    )
    kmeans_batch_size: int = Field(2048, ge=64, le=100_000, description="MiniBatchKMeans batch (descriptors)")
    kmeans_n_init: int = Field(3, ge=1, le=20, description="MiniBatchKMeans restarts (count)")
    cv_folds: int = Field(
        5,
        ge=0,
        le=20,
        description="Folds of the stratified cross-validation; 0 = none: C and gamma at the middle of their "
        "grids, no out-of-fold accuracy and no fitted confidence temperature (docs/terrain.md) (count)",
    )
    c_grid: list[float] = Field(
        [1.0, 10.0, 100.0], min_length=1, description="SVM C values tried by the grid search (unitless)"
    )
    gamma_grid: list[float] = Field(
        [0.25, 1.0, 4.0],
        min_length=1,
        description="RBF gamma values tried, as multiples of 1 / n_features (sklearn's 'scale' on "
        "standardised features; unitless)",
    )
    min_images_per_class: int = Field(
        10, ge=2, le=100_000, description="Fewest readable images a class folder may hold (count)"
    )
    seed: int = Field(0, ge=0, le=2**31 - 1, description="Seed of the vocabulary and the CV splits")

    @model_validator(mode="after")
    def _grids_positive(self) -> Self:
        if any(v <= 0 for v in self.c_grid) or any(v <= 0 for v in self.gamma_grid):
            raise ValueError("c_grid and gamma_grid values must be > 0")
        return self

    @model_validator(mode="after")
    def _folds_split(self) -> Self:
        # One fold has no held-out part: it is neither a cross-validation nor the explicit "none" (0).
        if self.cv_folds == 1:
            raise ValueError("cv_folds must be 0 (no cross-validation) or >= 2")
        return self


class RuntimeConfig(BaseModel):
    """The worker and the smoother: how labels reach the gait choice."""

    model_config = STRICT

    rate_hz: float = Field(
        5.0, gt=0.0, le=100.0, description="Highest rate at which the worker accepts frames (Hz)"
    )
    window: int = Field(5, ge=1, le=100, description="Labels in the majority-vote window (count)")
    agreement: int = Field(
        4, ge=1, le=100, description="Labels of the window that must agree before the class changes (count)"
    )
    min_confidence: float = Field(
        0.0,
        ge=0.0,
        le=1.0,
        description="labels whose class probability is below this do not vote: the gait is held and the "
        "label event says why; 0 = every label votes (docs/terrain.md#confidence-and-out-of-distribution) "
        "(unit)",
    )
    max_ood_score: float = Field(
        0.0,
        ge=0.0,
        le=1000.0,
        description="labels whose out-of-distribution score is above this do not vote (about 1 is like the "
        "training images); 0 = off",
    )
    stale_after_s: float = Field(
        1.5, gt=0.0, le=60.0, description="A label older than this is stale; the class is held (s)"
    )

    @model_validator(mode="after")
    def _agreement_fits(self) -> Self:
        if self.agreement > self.window:
            raise ValueError("agreement must be <= window")
        return self


def _ordered_range(name: str, lo: float, hi: float) -> None:
    if hi < lo:
        raise ValueError(f"{name} must be [min, max] with max >= min, got [{lo}, {hi}]")


class CaptureConfig(BaseModel):
    """``terrain-capture``: how the simulated robot records labelled frames.

    Each *session* is one simulator run with its own random start (place and heading on a patch),
    camera pitch and field of view (viewpoint), extra lamps and camera exposure (lighting). The robot
    walks an open-loop tripod and a frame is kept every ``every_steps`` steps, labelled with the terrain
    class at the centre of the camera's view. Frames of a session go to one sub-folder, so training
    cross-validates by session (see :mod:`amosctl.terrain.dataset`).
    """

    model_config = STRICT

    frames_per_class: int = Field(100, ge=1, le=100_000, description="Frames saved per class (count)")
    frames_per_session: int = Field(
        12, ge=1, le=10_000, description="Most frames one session contributes (count)"
    )
    max_sessions: int = Field(
        200, ge=1, le=100_000, description="Sessions tried before giving up on a class (count)"
    )
    every_steps: int = Field(
        8, ge=1, le=1000, description="Control steps between kept frames (8 = 0.3 s at 27 Hz) (steps)"
    )
    settle_steps: int = Field(
        20, ge=0, le=10_000, description="Steps walked before the first kept frame (steps)"
    )
    edge_margin_m: float = Field(
        0.5, ge=0.0, le=10.0, description="The walk stays at least this far inside a patch's edge (m)"
    )
    expected_speed_m_s: float = Field(
        0.16,
        ge=0.0,
        le=5.0,
        description="Walking speed assumed when placing a session's start (the sim's tripod on flat) (m/s)",
    )
    pitch_down_deg: tuple[float, float] = Field(
        (40.0, 55.0),
        description="Camera pitch below horizontal, drawn per session; pitch - fovy/2 >= 10 keeps the "
        "horizon out of view (deg)",
    )
    fovy_deg: tuple[float, float] = Field(
        (50.0, 60.0), description="Camera vertical field of view, drawn per session (deg)"
    )
    lamps: tuple[int, int] = Field((0, 2), description="Extra spot lamps per session (count)")
    lamp_height_m: tuple[float, float] = Field(
        (0.5, 1.5), description="Height of the extra lamps above the ground (m)"
    )
    exposure_gain: tuple[float, float] = Field(
        (0.6, 1.4), description="Camera exposure gain, drawn per session (unitless)"
    )
    exposure_gamma: tuple[float, float] = Field(
        (0.75, 1.35), description="Camera response gamma, drawn per session (unitless)"
    )
    white_balance: float = Field(
        0.1, ge=0.0, le=0.5, description="Per-channel white-balance error, +- this fraction (unitless)"
    )
    noise_std: float = Field(2.0, ge=0.0, le=50.0, description="Sensor noise on saved frames (8-bit levels)")
    seed: int = Field(0, ge=0, le=2**31 - 1, description="Seed of every random draw")

    @model_validator(mode="after")
    def _ranges(self) -> Self:
        for name in (
            "pitch_down_deg",
            "fovy_deg",
            "lamps",
            "lamp_height_m",
            "exposure_gain",
            "exposure_gamma",
        ):
            _ordered_range(name, *getattr(self, name))
        if not (self.pitch_down_deg[0] >= 0 and self.pitch_down_deg[1] <= 90):
            raise ValueError("pitch_down_deg must lie in [0, 90]")
        if not (self.fovy_deg[0] > 1 and self.fovy_deg[1] < 170):
            raise ValueError("fovy_deg must lie in (1, 170)")
        if self.lamps[0] < 0 or self.exposure_gain[0] <= 0 or self.exposure_gamma[0] <= 0:
            raise ValueError("lamps must be >= 0; exposure gain and gamma must be > 0")
        return self


class TerrainConfig(BaseModel):
    """The whole terrain classifier: classes, features, training, model file and runtime."""

    model_config = STRICT

    classes: list[str] = Field(
        list(TERRAIN_CLASSES), min_length=2, description="Class names = data folder names, in order"
    )
    model: str = Field(
        "terrain", min_length=1, description="Model file: a shipped name under models/ or a path (.skops)"
    )
    features: FeatureConfig = Field(default_factory=FeatureConfig)
    training: TrainingConfig = Field(default_factory=TrainingConfig)
    runtime: RuntimeConfig = Field(default_factory=RuntimeConfig)
    capture: CaptureConfig = Field(default_factory=CaptureConfig)

    @model_validator(mode="after")
    def _classes_unique(self) -> Self:
        if len(set(self.classes)) != len(self.classes):
            raise ValueError("class names must be unique")
        bad = [c for c in self.classes if not c or "/" in c or "\\" in c or c.startswith(".")]
        if bad:
            raise ValueError(f"class names must be plain folder names, got {bad}")
        return self
