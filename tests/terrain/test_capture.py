"""terrain-capture on the real simulator, session planning, and the shipped model on fresh sim frames."""

from __future__ import annotations

import functools
import json
import math

import cv2
import numpy as np
import pytest
from cli_helpers import run_amosctl
from gl_helpers import require_gl
from hypothesis import given, settings
from hypothesis import strategies as st

from amosctl.robot import DEFAULT_STEP_S, TERRAIN_CLASSES
from amosctl.terrain.capture import PatchArea, expose, plan_session
from amosctl.terrain.config import CaptureConfig

CLASSES = list(TERRAIN_CLASSES)


_amosctl = functools.partial(run_amosctl, flat_stderr=True)


@pytest.fixture(scope="module")
def captured(tmp_path_factory):
    require_gl()
    out = tmp_path_factory.mktemp("capture") / "data"
    proc = _amosctl(
        "terrain-capture",
        "--world", "flat", "--world", "loose", "--world", "rough", "--world", "vegetated",
        "--out", str(out), "--per-class", "3", "--seed", "7", "--json",
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    return out, json.loads(proc.stdout)


@pytest.mark.slow
def test_capture_writes_labelled_session_folders(captured):
    out, summary = captured
    assert summary["frames_per_class"] == dict.fromkeys(CLASSES, 3)
    world_of = {"hard": "flat", "loose": "loose", "rough": "rough", "vegetated": "vegetated"}
    for c in CLASSES:
        frames = sorted((out / c).glob("*/*.png"))
        assert len(frames) == 3
        for f in frames:
            assert f.parent.name.startswith(world_of[c] + "-s")  # single-class worlds: label = world
            img = cv2.imread(str(f))
            assert img.shape == (120, 160, 3)
    record = json.loads((out / "capture.json").read_text())
    assert sum(sum(s["frames"].values()) for s in record["session_plans"]) == 12


@pytest.mark.slow
def test_captured_sim_frames_are_told_apart_by_the_shipped_model(captured):
    """The model in models/ was trained on frames of other sessions (seed 0); these use seed 7."""
    from amosctl.paths import resolve
    from amosctl.terrain import dataset, model_io

    out, _ = captured
    clf, manifest = model_io.load_classifier(resolve("models", "terrain", suffix=".skops"))
    assert manifest.classes == CLASSES
    right = 0
    for c in CLASSES:
        for f in sorted((out / c).glob("*/*.png")):
            right += clf.predict(dataset.read_image(f)).cls == c
    assert right >= 11  # of 12


@pytest.mark.slow
@pytest.mark.gl
def test_capture_warns_about_a_class_no_world_has(tmp_path):
    proc = _amosctl("terrain-capture", "--world", "flat", "--out", str(tmp_path), "--per-class", "1")
    assert proc.returncode == 0
    assert "no patch of class loose, rough, vegetated" in proc.stderr
    assert len(list((tmp_path / "hard").glob("*/*.png"))) == 1


@settings(max_examples=100, deadline=None)
@given(
    x0=st.floats(-5, 5),
    w=st.floats(0.2, 6),
    y0=st.floats(-5, 5),
    h=st.floats(0.2, 6),
    seed=st.integers(0, 10_000),
)
def test_planned_walk_stays_inside_the_patch(x0, w, y0, h, seed):
    cfg = CaptureConfig()
    area = PatchArea("w", "hard", (x0, x0 + w), (y0, y0 + h))
    plan = plan_session(0, area, cfg, np.random.default_rng(seed), DEFAULT_STEP_S)
    path = (
        cfg.expected_speed_m_s
        * (cfg.settle_steps + cfg.frames_per_session * cfg.every_steps)
        * DEFAULT_STEP_S
    )
    end_x = plan.start_x + path * math.cos(math.radians(plan.start_yaw_deg))
    end_y = plan.start_y + path * math.sin(math.radians(plan.start_yaw_deg))
    m = cfg.edge_margin_m
    if min(w, h) > 2 * m + path + 1e-6:
        assert plan.walk_fits  # every heading fits a patch this roomy
    if min(w, h) <= 2 * m:
        assert not plan.walk_fits  # no heading fits: the margin alone fills the patch
    if plan.walk_fits:
        for px, py in ((plan.start_x, plan.start_y), (end_x, end_y)):
            assert x0 + m - 1e-9 <= px <= x0 + w - m + 1e-9
            assert y0 + m - 1e-9 <= py <= y0 + h - m + 1e-9
    assert cfg.pitch_down_deg[0] <= plan.pitch_down_deg <= cfg.pitch_down_deg[1]
    assert plan.pitch_down_deg - plan.fovy_deg / 2 >= 10 - 1e-9  # the horizon stays out of view


def test_expose_applies_gamma_gain_and_white_balance():
    cfg = CaptureConfig()
    plan = plan_session(
        0, PatchArea("w", "hard", (0, 3), (0, 3)), cfg, np.random.default_rng(1), DEFAULT_STEP_S
    )
    px = np.full((4, 4, 3), 128, np.uint8)
    got = expose(px, plan, 0.0, np.random.default_rng(0))
    expected = [
        min(255, round((128 / 255) ** plan.exposure_gamma * plan.exposure_gain * wb * 255))
        for wb in plan.white_balance
    ]
    assert got[0, 0].tolist() == expected


@pytest.mark.slow
def test_capture_refuses_a_folder_with_images(captured):
    out, _ = captured
    proc = _amosctl("terrain-capture", "--world", "flat", "--out", str(out), "--per-class", "1")
    assert proc.returncode == 1
    assert "already holds 12 images" in proc.stderr and "Traceback" not in proc.stderr
