"""Bad sensor input: clamped or treated as missing, counted, never reaching the state or the commands."""

from __future__ import annotations

import math

import numpy as np
import pytest
from ctl_helpers import config
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from amosctl.robot import N_LEGS, SensorReading
from amosctl.runtime.controller.controller import Controller

ANY_FLOAT = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([math.nan, math.inf, -math.inf, -1e308, 1e308, -0.5, 1.5, 0.0, 1.0]),
)


def arrays(n: int) -> st.SearchStrategy:
    return st.lists(ANY_FLOAT, min_size=n, max_size=n).map(lambda v: np.array(v, dtype=float))


READINGS = st.builds(
    SensorReading,
    t=ANY_FLOAT,
    foot_contact=arrays(N_LEGS),
    ultrasonic=arrays(2),
    ir=arrays(N_LEGS),
    current_a=ANY_FLOAT,
    inclinometer_deg=arrays(2),
    light=arrays(3),
    joint_angles=st.one_of(st.none(), arrays(19)),
)

ALL_ON = config(
    cpg={"mi": 0.19},
    forward_model={"start_step": 0},
    local_leg={"require_trained_model": False, "ir_elevation": True},
    obstacle={"enabled": True},
    phototaxis={"enabled": True},
    power={"enabled": True},
    backbone={"enabled": True, "start_step": 0},
)


def _good_reading() -> SensorReading:
    """Every foot on the ground, nothing seen, 1 A: a plausible reading with every value valid."""
    return SensorReading(
        foot_contact=np.ones(N_LEGS),
        ultrasonic=np.zeros(2),
        ir=np.zeros(N_LEGS),
        current_a=1.0,
        light=np.zeros(3),
    )


@pytest.mark.slow
@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(READINGS, min_size=1, max_size=12), st.integers(0, 60))
def test_any_sensor_values_give_finite_commands_within_limits(readings: list, warm: int) -> None:
    ctl = Controller(ALL_ON)
    lo, hi = ctl.joint_limits()
    good = _good_reading()
    for _ in range(warm):
        ctl.step(good)
    for r in readings:
        m = ctl.step(r).values
        assert m.shape == (19,) and np.all(np.isfinite(m))
        assert np.all(m >= lo) and np.all(m <= hi) and np.all(np.abs(m) <= 1.0)
        snap = ctl.snapshot_values()
        assert np.all(np.isfinite(snap))
    params = ctl.forward_model_params()
    assert all(math.isfinite(v) for v in params.w_rec + params.w_in + params.bias)


def test_invalid_values_are_counted_and_replaced_by_the_last_valid_one() -> None:
    ctl = Controller(config())
    names = ctl.snapshot_names()
    snap = dict(zip(names, range(len(names)), strict=True))
    good = _good_reading()
    ctl.step(good)
    v = ctl.snapshot_values()
    assert v[snap["sensors.invalid"]] == 0 and v[snap["sensors.missing"]] == 0
    bad = SensorReading(
        foot_contact=np.array([np.nan, 1.0, 1.0, 1.0, 1.0, 2.0]),  # NaN (missing) and out of range (clamped)
        ultrasonic=np.array([np.inf, 0.0]),
        ir=np.zeros(N_LEGS),
        current_a=-3.0,
        light=np.zeros(3),
    )
    ctl.step(bad)
    v = ctl.snapshot_values()
    assert v[snap["sensors.invalid"]] == 4 and v[snap["sensors.missing"]] == 2
    assert v[snap["sensors.invalid_total"]] == 4
    ctl.step(bad)
    assert ctl.snapshot_values()[snap["sensors.invalid_total"]] == 8
    # the NaN foot keeps its last valid value (contact): its preprocessed signal stays "stance"
    assert ctl.snapshot_values()[snap["fc.R1"]] < -0.9


def test_wrong_shaped_arrays_count_as_missing() -> None:
    ctl = Controller(config())
    r = SensorReading(foot_contact=np.ones(4), ultrasonic=np.zeros(2), ir=np.zeros(6), current_a=1.0)
    m = ctl.step(r).values
    assert np.all(np.isfinite(m))
    names = ctl.snapshot_names()
    assert ctl.snapshot_values()[names.index("sensors.missing")] >= 6


def test_missing_sensors_leave_the_open_loop_pattern_unchanged() -> None:
    a, b = Controller(config(cpg={"mi": 0.06})), Controller(config(cpg={"mi": 0.06}))
    nan = SensorReading.missing()
    garbage = SensorReading(foot_contact=np.full(6, np.inf), ultrasonic=np.full(2, -7.0), current_a=np.nan)
    for _ in range(800):
        assert np.array_equal(a.step(nan).values, b.step(garbage).values)
