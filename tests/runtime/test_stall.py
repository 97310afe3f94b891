"""Stalls in process: the loop on a manual clock that jumps (the process stopped between two beats), the
monitor's arithmetic on its own, and the watchdog when the whole process, not the driver, was frozen.

The real ``kill -STOP`` is in ``test_stall_process.py``.
"""

from __future__ import annotations

import asyncio
import time
from typing import Any

import numpy as np
import pytest

from amosctl.drivers.base import Driver
from amosctl.profile import Profile, load_profile
from amosctl.robot import MotorCommand, SensorReading
from amosctl.runtime.behaviour import BehaviourSelector
from amosctl.runtime.controller.controller import Controller
from amosctl.runtime.loop import ControlLoop, LoopOptions
from amosctl.runtime.outcome import Ended, LoopResult, Parked
from amosctl.runtime.pacing import ManualClock
from amosctl.runtime.park import park_pose_values
from amosctl.runtime.stall import Pause, Stalled, StallMonitor

STEP_S = 0.0372


class MemoryLog:
    """A LogSink that keeps the events and the step numbers."""

    def __init__(self) -> None:
        self.events: list[tuple[float, str, dict[str, Any]]] = []
        self.steps: list[int] = []

    def write_step(
        self, step: int, t: float, sensors: SensorReading, command: MotorCommand, snapshot: np.ndarray
    ) -> None:
        self.steps.append(step)

    def write_event(self, t: float, kind: str, data: dict[str, Any] | None = None) -> None:
        self.events.append((t, kind, dict(data or {})))

    def write_frame(self, t: float, frame: Any, frame_id: str = "camera") -> None:
        pass

    def close(self) -> None:
        pass

    def of(self, kind: str) -> list[dict[str, Any]]:
        return [d for _, k, d in self.events if k == kind]


def _profile(on_stall: str | None = None, **loop: float) -> Profile:
    p = load_profile("flat").profile.model_copy(deep=True)
    p.safety.on_stall = on_stall  # type: ignore[assignment]
    for k, v in loop.items():
        setattr(p.loop, k, v)
    return p


def _run(
    body: Driver,
    profile: Profile,
    *,
    clock: ManualClock | None = None,
    jump_after_step: dict[int, float] | None = None,
    **options: Any,
) -> tuple[LoopResult, MemoryLog]:
    """Run the loop; ``jump_after_step`` moves the manual clock on after a step, in the loop's own code
    between two driver calls, as a process stopped there would see it."""
    log = MemoryLog()
    jumps = dict(jump_after_step or {})

    def until() -> bool:
        assert clock is not None
        dt = jumps.pop(len(log.steps) - 1, None)
        if dt is not None:
            clock.advance(dt)
        return False

    loop = ControlLoop(
        loop_config=profile.loop,
        safety=profile.safety,
        driver=body,
        controller=Controller(profile.controller),
        behaviour=BehaviourSelector(profile),
        log=log,
        options=LoopOptions(handle_signals=False, until=until if jumps else None, **options),
        clock=clock,
        wall_clock=(lambda: clock.now()) if clock is not None else time.monotonic,
    )
    return loop.run(), log


# ----------------------------------------------------------------- the loop on a manual clock


def test_a_pause_between_calls_is_a_stall_and_parks_a_robot(toy_body) -> None:
    profile = _profile()  # on_stall unset: park, on a body in wall time
    clock = ManualClock(100.0)
    body = toy_body(realtime=True)
    result, log = _run(body, profile, clock=clock, jump_after_step={20: 3.0}, duration_s=5.0)
    assert result.ended is Ended.STALL and result.parked is Parked.COMPLETED
    assert isinstance(result.error, Stalled) and result.error.exit_code == 1
    assert "3.00 s" in result.error.message and "before step 21" in result.error.message
    assert result.steps == 21  # the step after the pause never sent a command
    assert np.array_equal(body.writes[-1], park_pose_values(profile.safety.park))
    (stall,) = log.of("stall")
    assert stall["step"] == 21 and stall["policy"] == "park" and stall["cause"] == "paused"
    assert stall["length_s"] == pytest.approx(3.0, abs=0.05)
    kinds = [k for _, k, _ in log.events]
    assert kinds.index("stall") < kinds.index("park") and "watchdog" not in kinds
    assert log.of("park")[0]["step"] == 21
    assert result.cadence["stalls"] == 1 and result.cadence["stall_max_ms"] == pytest.approx(3000, abs=50)


def test_on_stall_continue_logs_counts_and_walks_on(toy_body) -> None:
    profile = _profile("continue")
    clock = ManualClock()
    result, log = _run(
        toy_body(realtime=True), profile, clock=clock, jump_after_step={10: 1.0, 30: 2.0}, duration_s=2.0
    )
    assert result.ended is Ended.DURATION and result.error is None and result.parked is Parked.COMPLETED
    assert result.steps == int(np.ceil(2.0 / STEP_S - 1e-9))
    stalls = log.of("stall")
    assert [s["step"] for s in stalls] == [11, 31] and {s["policy"] for s in stalls} == {"continue"}
    assert [round(s["length_s"]) for s in stalls] == [1, 2]
    assert result.cadence["stalls"] == 2 and result.cadence["stall_max_ms"] == pytest.approx(2000, abs=50)
    assert result.cadence["overruns"] == 2  # the pacer's view of the same pauses


def test_the_simulators_realtime_continues_by_default(toy_body) -> None:
    clock = ManualClock()
    body = toy_body(realtime=False)  # paced only because the run asks for it (sim --realtime)
    result, log = _run(body, _profile(), clock=clock, jump_after_step={5: 1.0}, duration_s=1.0, realtime=True)
    assert result.ended is Ended.DURATION and result.error is None
    assert [s["policy"] for s in log.of("stall")] == ["continue"]


def test_on_stall_park_applies_to_the_simulator_when_asked(toy_body) -> None:
    clock = ManualClock()
    result, _ = _run(
        toy_body(), _profile("park"), clock=clock, jump_after_step={5: 1.0}, duration_s=1.0, realtime=True
    )
    assert result.ended is Ended.STALL and result.steps == 6


def test_a_gap_shorter_than_stall_s_is_only_an_overrun(toy_body) -> None:
    profile = _profile()
    assert profile.safety.stall_s == pytest.approx(0.2)
    clock = ManualClock()
    body = toy_body(realtime=True)
    result, log = _run(body, profile, clock=clock, jump_after_step={5: 0.15}, duration_s=1.0)
    assert result.ended is Ended.DURATION and not log.of("stall")
    assert result.cadence["stalls"] == 0 and result.cadence["stall_max_ms"] is None
    assert result.cadence["overruns"] == 1


def test_a_free_running_run_has_no_stalls(toy_body) -> None:
    clock = ManualClock()
    result, log = _run(toy_body(), _profile("park"), clock=clock, jump_after_step={5: 3.0}, duration_s=1.0)
    assert result.ended is Ended.DURATION and not log.of("stall")  # body time: a pause changes nothing


def test_stall_keys_are_validated() -> None:
    from amosctl.profile import SafetyConfig

    assert SafetyConfig().on_stall is None and SafetyConfig().stall_s == pytest.approx(0.2)
    for bad in ({"on_stall": "stop"}, {"stall_s": 0.0}, {"stall_s": 11.0}):
        with pytest.raises(ValueError):
            SafetyConfig.model_validate(bad)


# ----------------------------------------------------------------- the monitor on its own


class FakeTime:
    def __init__(self) -> None:
        self.t = 0.0
        self.cpu = 0.0


def test_monitor_records_gaps_and_names_their_cause() -> None:
    ft = FakeTime()
    mon = StallMonitor(lambda: ft.t, cpu=lambda: ft.cpu)
    mon.start()
    ft.t += 0.01
    mon.beat()
    ft.t += 1.0  # stopped: no CPU time
    mon.beat()
    ft.t += 0.6
    ft.cpu += 0.6  # busy: a thread computed the whole time
    mon.beat()
    ft.t += 0.06  # above the recording floor, below stall_s
    mon.beat()
    took = mon.take(0.2)
    assert [p.cause for p in took] == ["paused", "busy"]
    assert [p.length_s for p in took] == [pytest.approx(1.0), pytest.approx(0.6)]
    assert mon.take(0.2) == []  # handed out once
    # a call that began 0.5 s into the stopped second: 0.5 s of it and the short gap were the process's
    # (it did not run), the busy gap is not (a driver holding the GIL is the driver's time)
    assert mon.paused_since(0.51) == pytest.approx(0.5 + 0.06)
    assert mon.paused_since(ft.t) == 0.0


def test_a_pause_as_event_data() -> None:
    assert Pause(1.0, 2.5, 0.001).as_event() == {"length_s": 1.5, "cause": "paused", "cpu_s": 0.001}


def test_start_forgets_the_time_before_the_walk() -> None:
    ft = FakeTime()
    mon = StallMonitor(lambda: ft.t, cpu=lambda: ft.cpu)
    ft.t += 5.0  # opening the body
    mon.start()
    ft.t += 0.01
    assert mon.take(0.05) == []


def test_the_heartbeat_beats_while_the_loop_waits() -> None:
    mon = StallMonitor(time.monotonic)

    async def go() -> None:
        task = asyncio.create_task(mon.run(0.005))
        mon.start()
        await asyncio.sleep(0.3)  # an idle loop (a pacer's sleep, a driver call): the heartbeat goes on
        task.cancel()

    asyncio.run(go())
    assert mon.take(0.05) == []


# ----------------------------------------------------------------- the watchdog when the process froze


def _frozen_run(
    toy_body: type, *, freeze_s: float, own_s: float, watchdog_s: float
) -> tuple[LoopResult, MemoryLog]:
    """A run whose 6th read behaves as if the whole process were stopped for ``freeze_s``: the loop's
    thread is blocked that long (a callback that sleeps on the event loop) and the read is held as long,
    then needs ``own_s`` more of its own to finish."""
    event_loop: list[asyncio.AbstractEventLoop] = []

    class FrozenRead(toy_body):  # type: ignore[misc, valid-type]
        def read(self) -> SensorReading:
            if self.reads == 5:
                event_loop[0].call_soon_threadsafe(time.sleep, freeze_s)
                time.sleep(freeze_s + own_s)
            return super().read()

    profile = _profile("continue", watchdog_s=watchdog_s)
    profile.safety.park_time_s = 0.2  # a real-time park: keep it short
    log = MemoryLog()
    loop = ControlLoop(
        loop_config=profile.loop,
        safety=profile.safety,
        driver=FrozenRead(realtime=True),
        controller=Controller(profile.controller),
        behaviour=BehaviourSelector(profile),
        log=log,
        options=LoopOptions(handle_signals=False, duration_s=0.6),
    )

    async def go() -> LoopResult:
        event_loop.append(asyncio.get_running_loop())
        return await loop.run_async()

    return asyncio.run(go()), log


def test_a_call_the_whole_process_slept_through_is_a_stall_not_a_watchdog(toy_body) -> None:
    # the read's own time is 30 ms, under the 0.1 s watchdog; 0.6 s of its wait the process was frozen
    result, log = _frozen_run(toy_body, freeze_s=0.6, own_s=0.03, watchdog_s=0.1)
    assert result.ended is Ended.DURATION, result.error
    assert result.error is None and not log.of("watchdog")
    (stall,) = log.of("stall")
    assert stall["cause"] == "paused" and stall["length_s"] == pytest.approx(0.6, abs=0.1)
    assert stall["step"] == 5 and result.cadence["stalls"] == 1


def test_a_driver_that_hangs_beyond_a_pause_still_trips_the_watchdog(toy_body) -> None:
    # frozen 0.3 s, then the read hangs 0.5 s more on its own: over the 0.1 s watchdog
    result, log = _frozen_run(toy_body, freeze_s=0.3, own_s=0.5, watchdog_s=0.1)
    assert result.ended is Ended.WATCHDOG
    assert result.error is not None and "read() did not return within 0.1 s" in result.error.message
    assert "not counting 0.3" in result.error.message
