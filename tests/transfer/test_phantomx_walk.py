"""The second body (bodies/phantomx.toml) walks with AMOS II's unchanged network, its feet sensed by load."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from amosctl.analysis.gait import analyse_contacts
from amosctl.app import RunRequest, run
from amosctl.app.gait import contact_threshold
from amosctl.robot import LEG_NAMES
from amosctl.runtime.controller.config import PreprocessingConfig
from amosctl.runtime.log import open_log

STEP_S = 0.0372


@pytest.mark.slow
def test_phantomx_walks_forward_at_the_cpg_stride_on_flat(tmp_path: Path) -> None:
    # measured (docs/bodies.md#phantomx): 30 s at MI 0.15 -> 2.40 m; 10 s here, so half of a third of it
    result = run(
        RunRequest(
            profile="phantomx",
            world="flat",
            mi=0.15,
            duration_s=10.0,
            calibration="none",
            log=str(tmp_path / "walk.mcap"),
        )
    )
    s = result.summary
    assert not s.fell
    assert s.forward_m > 0.5 * 2.40 / 3
    contacts = np.array([step.sensors.foot_contact for step in open_log(result.log).steps()])
    assert set(np.unique(contacts[np.isfinite(contacts)])) <= {0.0, 1.0}  # the load sensor's switch values
    gait = analyse_contacts(contacts[len(contacts) // 3 :], STEP_S, contact_threshold(PreprocessingConfig()))
    assert gait.label == "tripod", (gait.label, gait.group_spread)  # measured: both groups within 0.12
    assert 0.65 <= 1.0 / (gait.period_steps * STEP_S) <= 0.95  # the paper's "about 0.8 Hz"


def _walk_with_touch(world: str, steps: int, calibration: str | None) -> tuple[np.ndarray, np.ndarray]:
    """The PhantomX at MI 0.15 on ``world``: (steps, 6) load-estimated contact and foot touch force (N)."""
    from amosctl.body import load_body
    from amosctl.drivers.sim import SimDriver
    from amosctl.profile import load_profile
    from amosctl.runtime.calibration import load_calibration
    from amosctl.runtime.controller.controller import Controller

    prof = load_profile("phantomx").profile
    body = load_body("phantomx")
    params = None if calibration is None else load_calibration(calibration)[0].forward_models()
    controller = Controller(prof.controller, params, body)
    controller.set_mi(0.15)
    driver = SimDriver(world=world, config=prof.sim, step_s=prof.loop.step_s, seed=0, body=body)
    driver.start()
    estimate, touch = [], []
    try:
        for _ in range(steps):
            reading = driver.read()
            estimate.append(reading.foot_contact)
            touch.append(driver._sensors.foot_force_n(driver.d))
            driver.write(controller.step(reading))
    finally:
        driver.close()
    return np.array(estimate), np.array(touch)


@pytest.mark.slow
@pytest.mark.parametrize("world", ["flat", "drop-2.5cm"])
def test_leg_force_contact_agrees_with_the_foot_touch(world: str) -> None:
    # measured (docs/bodies.md#load-contact-sensor): 0.95 of the leg-steps on both worlds, the lowest leg
    # 0.91 (the femur load alone: 0.84); a foot "touches" when it carries more than 1 N. The first 100
    # steps stand and start.
    estimate, touch = _walk_with_touch(world, 800, None)
    agree = ((estimate > 0.5) == (touch > 1.0))[100:]
    assert agree.mean() > 0.93
    assert agree.mean(axis=0).min() > 0.88  # every leg


@pytest.mark.slow
def test_all_six_forward_models_learn_the_load_contact_within_2500_steps(tmp_path: Path) -> None:
    # measured (docs/bodies.md#phantomx): R1 653, R2 533, R3 1135, L1 1840, L2 1101, L3 1046 steps; with
    # the stiffer compliance slope 64, L3's foot left the floor before its swing and its model never learned
    from amosctl.app import CalibrateRequest, calibrate

    report = calibrate(
        CalibrateRequest(
            out=tmp_path / "px.toml", profile="phantomx", max_steps=2500, log=str(tmp_path / "c.mcap")
        )
    )
    done = {name for name in LEG_NAMES if report.calibration.leg(name).converged}
    assert done == set(LEG_NAMES), done


@pytest.mark.slow
def test_the_shipped_forward_models_search_on_a_drop_and_not_on_flat(tmp_path: Path) -> None:
    # measured (docs/bodies.md#the-transfer-measured), 15 s at MI 0.15 with calibrations/phantomx-sim.toml:
    # flat 0 onsets, drop-2.5cm 2 (L2, L3: the soft legs absorb most of the drop), drop-3.5cm 5
    onsets = {}
    for world in ("flat", "drop-2.5cm"):
        result = run(
            RunRequest(
                profile="phantomx", world=world, mi=0.15, duration_s=15.0, log=str(tmp_path / f"{world}.mcap")
            )
        )
        assert not result.summary.fell
        onsets[world] = sum(result.summary.searching_events.values())
    assert onsets["flat"] == 0
    assert onsets["drop-2.5cm"] >= 1
