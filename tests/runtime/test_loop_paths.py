"""The loop's less travelled paths (refused damage, signals, a failing log, a hung driver, terrain labels,
driver flags, joint limits) and the small parts it is made of, each on its own."""

from __future__ import annotations

import os
import signal
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from amosctl.drivers.base import Driver, DriverError, EndOfStream, GroundTruth, Unsupported
from amosctl.errors import AmosError
from amosctl.profile import Profile, load_profile
from amosctl.robot import MotorCommand, SensorReading
from amosctl.runtime.behaviour import BehaviourSelector
from amosctl.runtime.controller.controller import Controller
from amosctl.runtime.loop import ControlLoop, LoopOptions
from amosctl.runtime.mission import parse_damage
from amosctl.runtime.observer import BodyObserver
from amosctl.runtime.outcome import Ended, LoopResult, Parked
from amosctl.runtime.park import park_pose_values, park_steps
from amosctl.runtime.progress import Progress, ProgressReporter
from amosctl.runtime.reflexes import ReflexMonitor
from amosctl.runtime.terrain_events import TerrainEvents


class MemoryLog:
    """A LogSink that keeps events in memory and can be told to fail (a full disk) at a step."""

    def __init__(self, fail_at_step: int | None = None) -> None:
        self.fail_at_step = fail_at_step
        self.events: list[tuple[float, str, dict[str, Any]]] = []
        self.steps: list[int] = []

    def write_step(
        self, step: int, t: float, sensors: SensorReading, command: MotorCommand, snapshot: np.ndarray
    ) -> None:
        if self.fail_at_step is not None and step >= self.fail_at_step:
            raise AmosError("disk full")
        self.steps.append(step)

    def write_event(self, t: float, kind: str, data: dict[str, Any] | None = None) -> None:
        self.events.append((t, kind, dict(data or {})))

    def write_frame(self, t: float, frame: Any, frame_id: str = "camera") -> None:
        pass

    def close(self) -> None:
        pass

    def kinds(self) -> list[str]:
        return [k for _, k, _ in self.events]


def _profile() -> Profile:
    return load_profile("flat").profile.model_copy(deep=True)


def _loop(
    body: Driver,
    profile: Profile | None = None,
    *,
    log: MemoryLog | None = None,
    controller: Controller | None = None,
    terrain: Any = None,
    on_progress: Callable[[Progress], None] | None = None,
    wall_clock: Callable[[], float] | None = None,
    **options: Any,
) -> ControlLoop:
    profile = profile or _profile()
    extra: dict[str, Any] = {} if wall_clock is None else {"wall_clock": wall_clock}
    return ControlLoop(
        loop_config=profile.loop,
        safety=profile.safety,
        driver=body,
        controller=controller or Controller(profile.controller),
        behaviour=BehaviourSelector(profile),
        log=log,
        options=LoopOptions(**{"handle_signals": False, **options}),
        terrain=terrain,
        on_progress=on_progress,
        **extra,
    )


def _ticks(dt: float = 1.0) -> Callable[[], float]:
    """A wall clock that advances ``dt`` per reading."""
    now = [0.0]

    def read() -> float:
        now[0] += dt
        return now[0]

    return read


# ----------------------------------------------------------------- refused requests and the error taxonomy


def test_refused_damage_parks_and_names_the_request(toy_body) -> None:
    class NoDamage(toy_body):  # type: ignore[misc, valid-type]
        def set_joint_fault(self, motor: int, fault: Any) -> None:
            Driver.set_joint_fault(self, motor, fault)  # the contract's default: Unsupported

    body = NoDamage()
    log = MemoryLog()
    result = _loop(body, log=log, duration_s=2.0, damage=[parse_damage("R2.CTr=limp@0.5")]).run()
    assert result.ended is Ended.UNSUPPORTED
    assert isinstance(result.error, Unsupported) and result.error.exit_code == 2
    assert "R2.CTr=limp@0.5" in result.error.message
    assert "cannot simulate joint damage" in result.error.message
    assert result.parked is Parked.COMPLETED  # it had walked until then: the legs are parked
    assert body.calls == ["open", "start", "stop", "close"]
    assert "unsupported" in log.kinds() and "fault" not in log.kinds()


def test_refused_damage_before_the_first_step_has_nothing_to_park(toy_body) -> None:
    class NoDamage(toy_body):  # type: ignore[misc, valid-type]
        def set_joint_fault(self, motor: int, fault: Any) -> None:
            raise Unsupported("the toy driver cannot simulate joint damage")

    body = NoDamage()
    result = _loop(body, duration_s=1.0, damage=[parse_damage("FL0=locked")]).run()
    assert result.ended is Ended.UNSUPPORTED and result.steps == 0
    assert result.parked is Parked.SKIPPED and body.writes == []


def test_end_of_stream_is_not_a_driver_failure() -> None:
    assert not issubclass(EndOfStream, DriverError)
    assert issubclass(EndOfStream, AmosError) and EndOfStream("x").exit_code == 0
    assert issubclass(Unsupported, DriverError) and Unsupported("x").exit_code == 2


# ----------------------------------------------------------------- signals, log failure, hung driver, until


def test_a_signal_parks_and_a_second_one_aborts_the_park(toy_body) -> None:
    profile = _profile()
    body = toy_body()
    sent = {"walking": 0, "parking": 0}

    def on_progress(p: Progress) -> None:
        if p.phase in sent and not sent[p.phase] and (p.phase == "parking" or p.step == 10):
            sent[p.phase] = 1
            os.kill(os.getpid(), signal.SIGINT)

    result = _loop(
        body, profile, on_progress=on_progress, wall_clock=_ticks(), duration_s=5.0, handle_signals=True
    ).run()
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # handlers removed again
    assert result.ended is Ended.INTERRUPTED and result.interrupted and result.error is None
    # the signal arrives through the event loop: the step it lands in finishes, then the loop stops
    assert 10 <= result.steps < 20
    assert result.parked is Parked.ABORTED
    n_park = park_steps(profile.safety.park_time_s, profile.loop.step_s)
    assert result.steps < len(body.writes) < result.steps + n_park


def test_a_failing_log_still_parks(toy_body) -> None:
    profile = _profile()
    body = toy_body()
    result = _loop(body, profile, log=MemoryLog(fail_at_step=5), duration_s=2.0).run()
    assert result.ended is Ended.ERROR and result.error is not None and "disk full" in result.error.message
    assert result.steps == 5  # the step whose record failed is not counted
    assert result.parked is Parked.COMPLETED
    assert np.array_equal(body.writes[-1], park_pose_values(profile.safety.park))


def test_a_driver_hung_past_the_park_time_fails_the_park(toy_body) -> None:
    profile = _profile()
    profile.loop.watchdog_s = 0.05
    profile.safety.park_time_s = 0.1
    log = MemoryLog()
    result = _loop(toy_body(realtime=True, stall_at=3, stall_s=0.5), profile, log=log, duration_s=2.0).run()
    assert result.ended is Ended.WATCHDOG and result.parked is Parked.FAILED
    assert ("park_failed", {"message": "driver hung"}) in [(k, d) for _, k, d in log.events]


def test_until_ends_the_run_as_condition(toy_body) -> None:
    body = toy_body()
    result = _loop(body, duration_s=5.0, until=lambda: len(body.writes) >= 7).run()
    assert result.ended is Ended.CONDITION and result.steps == 7


def test_a_bad_rate_is_refused(toy_body) -> None:
    with pytest.raises(ValueError, match="rate"):
        _loop(toy_body(), rate=0.0)


# ----------------------------------------------------------------- contracts: joint limits, diagnostics


def test_commands_stay_inside_the_controllers_joint_limits(toy_body) -> None:
    profile = _profile()

    class Narrow(Controller):
        def joint_limits(self) -> tuple[np.ndarray, np.ndarray]:
            return np.full(19, -0.1), np.full(19, 0.1)

    body = toy_body()
    _loop(body, profile, controller=Narrow(profile.controller), duration_s=1.0, park=False).run()
    assert body.writes and all(np.all(np.abs(w) <= 0.1 + 1e-12) for w in body.writes)


def test_driver_flags_are_logged_when_they_change(toy_body) -> None:
    class Flaky(toy_body):  # type: ignore[misc, valid-type]
        def diagnostics(self) -> dict[str, Any]:
            return {"flags": {"current": "stuck"} if 5 <= self.reads < 8 else {}}

    assert toy_body().diagnostics() == {"flags": {}}  # the contract's default
    log = MemoryLog()
    _loop(Flaky(), log=log, duration_s=1.0).run()
    flags = [d for _, k, d in log.events if k == "driver_flags"]
    assert flags == [{"step": 4, "flags": {"current": "stuck"}}, {"step": 7, "flags": {}}]


# ----------------------------------------------------------------- terrain labels


class ScriptedTerrain:
    """A TerrainSource whose classifications are scripted per submitted frame."""

    def __init__(self, script: list[tuple[str, float, float] | None], stable: list[str | None]) -> None:
        self._script, self._stable = script, stable
        self.submitted = 0
        self._k = 0

    def submit(self, frame: Any) -> None:
        self.submitted += 1

    def label(self) -> str | None:
        return self._stable[min(self._k, len(self._stable) - 1)]

    def raw_label(self) -> tuple[str, float, float] | None:
        raw = self._script[min(self._k, len(self._script) - 1)]
        self._k += 1
        return raw


def test_terrain_events_one_per_classified_frame_and_per_label_change() -> None:
    events: list[tuple[float, str, dict[str, Any]]] = []
    source = ScriptedTerrain(
        script=[None, ("grass", 0.9, 1.0), ("grass", 0.9, 1.0), ("gravel", 0.6, 2.0)],
        stable=[None, None, "grass", "grass"],
    )
    feed = TerrainEvents(source, lambda t, kind, data: events.append((t, kind, data)))
    labels = [feed.update(step, float(step), camera=object() if step % 2 else None) for step in range(4)]
    assert labels == [None, None, "grass", "grass"]
    assert source.submitted == 2
    assert [(k, d.get("class"), d.get("to")) for _, k, d in events] == [
        ("terrain_label", "grass", None),
        ("terrain", None, "grass"),
        ("terrain_label", "gravel", None),
    ]
    assert events[0][2] == {"step": 1, "class": "grass", "confidence": 0.9, "frame_t": 1.0, "stable": None}
    assert events[1][2] == {"step": 2, "from": None, "to": "grass"}


# ----------------------------------------------------------------- the parts


def _gt(x: float, *, yaw_deg: float = 0.0, fell: bool = False, power_w: float = 5.0) -> GroundTruth:
    return GroundTruth(np.array([x, 0.0, 0.1]), yaw_deg, 0.0, 0.0, fell, power_w)


def test_body_observer_odometry_energy_and_fall() -> None:
    body = BodyObserver(step_s=0.5)
    assert body.distance() == (None, None) and body.path_m is None and body.energy_j is None
    body.start(_gt(1.0, yaw_deg=180.0))
    assert body.energy_j is None and body.path_m == 0.0  # the start costs nothing
    assert body.observe(_gt(0.5), None) is False
    assert body.observe(_gt(0.0, fell=True), None) is True  # the first fallen step, once
    assert body.observe(_gt(0.0, fell=False), None) is False and body.fell is True
    distance, forward = body.distance()
    assert distance == pytest.approx(1.0) and forward == pytest.approx(1.0)  # walked along a 180 deg start
    assert body.path_m == pytest.approx(1.0)
    assert body.energy_j == pytest.approx(3 * 5.0 * 0.5)


def test_body_observer_without_ground_truth_uses_current() -> None:
    body = BodyObserver(step_s=1.0)
    body.start(None)
    sensors = SensorReading.missing(0.0)
    body.observe(None, sensors)
    assert body.energy_j is None and body.power_w is None and body.fell is None  # NaN current: unknown


def test_progress_reports_are_throttled_to_the_panel_interval() -> None:
    seen: list[Progress] = []
    now = iter(np.arange(0.0, 10.0, 0.1))
    reporter = ProgressReporter(
        seen.append,
        interval_s=0.25,
        wall_clock=lambda: float(next(now)),
        body=BodyObserver(0.1),
        reflexes=ReflexMonitor(()),
        behaviour=BehaviourSelector(_profile()),
    )
    assert reporter.enabled
    reporter.start(0.0)
    for step in range(1, 11):  # wall 0.0, 0.1, ... 0.9
        reporter.report(step, step * 0.1, "walking")
    assert [p.step for p in seen] == [1, 4, 7, 10]
    assert seen[0].distance_m is None and seen[0].segment is None and seen[0].phase == "walking"
    silent = ProgressReporter(
        None, interval_s=0.25, wall_clock=lambda: 0.0, body=BodyObserver(0.1),
        reflexes=ReflexMonitor(()), behaviour=BehaviourSelector(_profile()),
    )  # fmt: skip
    assert not silent.enabled
    silent.report(1, 0.1, "walking")


def test_reflex_monitor_counts_onsets_and_reads_active_flags() -> None:
    names = ("searching.R1", "elevation.L3", "other")
    monitor = ReflexMonitor(names)
    onsets = (("searching_onset", "R1"), ("elevation_onset", "L3"), ("x", "R1"))
    monitor.update(np.array([1.0, 0.0, 1.0]), onsets)
    assert monitor.searching[0] and not any(monitor.elevation)
    assert monitor.searching_events["R1"] == 1 and monitor.elevation_events["L3"] == 1
    monitor.update(None, ())
    assert monitor.searching[0]  # no snapshot: the flags stay


def test_loop_result_uses_the_shared_enums(toy_body) -> None:
    result = _loop(toy_body(), duration_s=0.2).run()
    assert isinstance(result, LoopResult)
    assert result.ended is Ended.DURATION and result.parked is Parked.COMPLETED
