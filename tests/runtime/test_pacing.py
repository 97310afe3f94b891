"""Pacing on a manual clock: deadlines on a fixed grid (no drift), overruns counted, slots skipped."""

from __future__ import annotations

import asyncio

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from amosctl.runtime.pacing import CadenceStats, ManualClock, Pacer

PERIOD = 0.0372


def _run(work: list[float], period: float = PERIOD, start: float = 100.0) -> tuple[list[float], Pacer]:
    clock = ManualClock(start)
    pacer = Pacer(period, clock)
    starts: list[float] = []

    async def go() -> None:
        pacer.start()
        for w in work:
            starts.append(await pacer.begin_step())
            clock.advance(w)

    asyncio.run(go())
    return starts, pacer


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(min_value=0.0, max_value=0.99 * PERIOD), min_size=2, max_size=300))
def test_steps_start_on_the_grid_whatever_the_work(work: list[float]) -> None:
    starts, pacer = _run(work)
    expected = 100.0 + PERIOD * np.arange(len(work))
    # every start is exactly on t0 + k * period: sleep error cannot accumulate
    assert np.max(np.abs(np.array(starts) - expected)) < 1e-9
    assert pacer.overruns == 0


def test_overrun_counted_and_grid_kept() -> None:
    # step 3 takes 2.5 periods: it ends in slot 5 (between 5 and 6 periods after t0).
    work = [0.01, 0.01, 0.01, 2.5 * PERIOD, 0.01, 0.01, 0.01]
    starts, pacer = _run(work, start=0.0)
    assert pacer.overruns == 1
    t_end_of_long = 3 * PERIOD + 2.5 * PERIOD
    # the step after the long one starts at once (late), not at a grid point
    assert abs(starts[4] - t_end_of_long) < 1e-12
    # then the schedule is back on the grid at the next slot after the late start (slot 6), not bursting
    assert abs(starts[5] - 6 * PERIOD) < 1e-12
    assert abs(starts[6] - 7 * PERIOD) < 1e-12


def test_each_late_step_is_one_overrun() -> None:
    work = [1.2 * PERIOD] * 10
    _, pacer = _run(work)
    # every step but the first finds its deadline already passed
    assert pacer.overruns == 9


def test_cadence_report_statistics() -> None:
    stats = CadenceStats(0.01)
    t = 0.0
    periods = [0.01] * 98 + [0.02, 0.05]
    stats.tick(t)
    for p in periods:
        t += p
        stats.tick(t)
    rep = stats.report()
    arr = np.array(periods) * 1e3
    assert rep.steps == 101
    assert abs(rep.period_median_ms - 10.0) < 1e-9
    assert abs(rep.period_max_ms - 50.0) < 1e-9
    assert abs(rep.period_p99_ms - np.percentile(arr, 99)) < 1e-9
    assert abs(rep.deviation_p99_ms - np.percentile(np.abs(arr - 10.0), 99)) < 1e-9
