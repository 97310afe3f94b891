"""The control loop: one asyncio task per run that owns time.

Each step: ``driver.read()`` -> behaviour (MI, direction, switches) -> ``controller.step()`` ->
:func:`~amosctl.runtime.park.limit_command` -> ``driver.write()`` -> log. Steps are paced on monotonic
deadlines (:mod:`amosctl.runtime.pacing`) when the body runs in wall time (hardware) or ``--realtime``
asks for it; otherwise they run as fast as the body allows, and body time is step x step_s.

Stopping, in every case the same order: park (ease the legs to the profile's park pose in at most
``safety.park_time_s``), ``driver.stop()``, ``driver.close()``, finish the log. Causes:

- the duration or the mission ends, the body falls (``loop.stop_on_fall``), or a replay runs out (no
  park: a recording has no legs);
- SIGINT/SIGTERM: the current step finishes, then the park; a second signal aborts the park;
- driver faults: up to ``loop.fault_limit`` in a row are tolerated (a failed read holds the last command,
  a failed write is retried next step); one more parks the robot and fails the run;
- the watchdog: in a paced run, a step whose driver calls take longer than ``loop.watchdog_s`` parks the
  robot and fails the run. (In an as-fast-as-possible run wall time has no effect on the body, so there is
  nothing to guard.) Paced runs make every driver call on one dedicated driver thread, so a hung call
  cannot hang the loop and thread-bound bodies (a GL camera context) always see the same thread.

Nothing here prints: progress goes to an ``on_progress`` callback, the outcome to :class:`LoopResult`.
"""

from __future__ import annotations

import asyncio
import contextlib
import math
import signal
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from amosctl.drivers.base import Driver, DriverError, DriverFault, EndOfStream, GroundTruth
from amosctl.errors import AmosError
from amosctl.profile import LoopConfig, SafetyConfig
from amosctl.robot import LEG_NAMES, SUPPLY_VOLTAGE_V, MotorCommand, SensorReading
from amosctl.runtime.behaviour import BehaviourSource, apply_drive
from amosctl.runtime.mission import DamageSpec
from amosctl.runtime.outcome import Ended, LoopResult, Parked
from amosctl.runtime.pacing import Clock, FreeRunner, MonotonicClock, Pacer
from amosctl.runtime.park import limit_command, park_pose_values, park_steps, park_trajectory
from amosctl.runtime.progress import Progress


class WatchdogTripped(AmosError):
    """A real-time step stalled beyond the watchdog limit."""


class ControllerLike(Protocol):
    """What the loop needs from the controller."""

    def snapshot_names(self) -> tuple[str, ...]: ...

    def step(self, sensors: SensorReading) -> MotorCommand: ...

    def snapshot_values(self) -> np.ndarray: ...

    def events(self) -> tuple[tuple[str, str], ...]: ...

    def set_mi(self, mi: float) -> None: ...

    def set_direction(self, name: str) -> None: ...

    def set_switches(self, **switches: bool) -> None: ...


class LogSink(Protocol):
    """What the loop needs from the log writer."""

    def write_step(
        self, step: int, t: float, sensors: SensorReading, command: MotorCommand, snapshot: np.ndarray
    ) -> None: ...

    def write_event(self, t: float, kind: str, data: dict[str, Any] | None = None) -> None: ...

    def write_frame(self, t: float, frame: Any, frame_id: str = "camera") -> None: ...

    def close(self) -> None: ...


class TerrainSource(Protocol):
    """A terrain classifier running off the loop: fed camera frames, asked for its current label."""

    def submit(self, frame: Any) -> None: ...

    def label(self) -> str | None:
        """The smoothed class that chooses the gait (None until one is established)."""
        ...

    def raw_label(self) -> tuple[str, float, float] | None:
        """The newest unsmoothed classification: (class, confidence in [0, 1], frame time in s)."""
        ...


class ReflexMonitor:
    """Counts the controller's searching and elevation onsets per leg, and knows which are active now."""

    def __init__(self, names: tuple[str, ...]) -> None:
        index = {n: i for i, n in enumerate(names)}
        self._s = [index.get(f"searching.{leg}") for leg in LEG_NAMES]
        self._e = [index.get(f"elevation.{leg}") for leg in LEG_NAMES]
        self.searching = [False] * len(LEG_NAMES)
        self.elevation = [False] * len(LEG_NAMES)
        self.onsets: dict[str, dict[str, int]] = {
            "searching_onset": dict.fromkeys(LEG_NAMES, 0),
            "elevation_onset": dict.fromkeys(LEG_NAMES, 0),
        }

    def update(self, snapshot: np.ndarray | None, events: tuple[tuple[str, str], ...]) -> None:
        for kind, leg in events:
            counts = self.onsets.get(kind)
            if counts is not None and leg in counts:
                counts[leg] += 1
        if snapshot is None:
            return
        self.searching = [i is not None and snapshot[i] > 0.5 for i in self._s]
        self.elevation = [i is not None and snapshot[i] > 0.5 for i in self._e]


@dataclass(slots=True)
class LoopOptions:
    """How one run is paced and bounded (the composition in the CLI fills this)."""

    duration_s: float | None = None
    realtime: bool = False
    """Pace steps in wall time even for a body that does not need it (simulator ``--realtime``)."""
    rate: float = 1.0
    """Speed factor for paced runs (replay ``--rate``): the period is step_s / rate."""
    damage: list[DamageSpec] = field(default_factory=list)
    handle_signals: bool = True
    """Install SIGINT/SIGTERM handlers (main thread only)."""
    park: bool = True
    """Park before stopping (off for a replay body that has no legs)."""
    until: Callable[[], bool] | None = None
    """Checked after every step; True ends the run (``ended = "condition"``), e.g. calibration done."""


class ControlLoop:
    """One run of the control loop; :meth:`run` returns a :class:`LoopResult` and never raises AmosError."""

    def __init__(
        self,
        *,
        loop_config: LoopConfig,
        safety: SafetyConfig,
        driver: Driver,
        controller: ControllerLike,
        behaviour: BehaviourSource,
        log: LogSink | None,
        options: LoopOptions,
        clock: Clock | None = None,
        terrain: TerrainSource | None = None,
        on_progress: Callable[[Progress], None] | None = None,
        wall_clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.loop_config = loop_config
        self.safety = safety
        self.driver = driver
        self.controller = controller
        self.behaviour = behaviour
        self.log = log
        self.options = options
        self.terrain = terrain
        self.on_progress = on_progress
        self.step_s = loop_config.step_s
        self.paced = driver.info.realtime or options.realtime
        self.clock = clock or MonotonicClock(loop_config.fine_wait_s)
        self._wall = wall_clock
        if options.rate <= 0 or not math.isfinite(options.rate):
            raise ValueError("rate must be a finite number > 0")
        self._executor = (
            ThreadPoolExecutor(max_workers=1, thread_name_prefix="amosctl-driver") if self.paced else None
        )
        self._inflight: asyncio.Future[Any] | None = None
        self._want_snapshot = log is not None or on_progress is not None
        self._log_error: AmosError | None = None
        self.pacer: Pacer | FreeRunner = (
            Pacer(self.step_s / options.rate, self.clock) if self.paced else FreeRunner(self.clock)
        )
        self.reflexes = ReflexMonitor(tuple(controller.snapshot_names()))
        self._signals = 0
        self._last = park_pose_values(safety.park)
        limits = getattr(controller, "joint_limits", None)
        lo, hi = limits() if limits is not None else (-1.0, 1.0)
        self._lower = np.maximum(lo, -1.0)
        self._upper = np.minimum(hi, 1.0)
        self._have_command = False
        self._faults_in_row = 0
        """Driver faults in a row so far (a good write resets it)."""
        self._pending_damage = sorted(options.damage, key=lambda d: d.at_s)
        self._t0_wall = 0.0
        self._start_pos: np.ndarray | None = None
        self._start_yaw = 0.0
        self._pos: np.ndarray | None = None
        self._energy = 0.0
        self._energy_known = False
        self._path = 0.0
        self._terrain_label: str | None = None
        self._terrain_raw_t: float | None = None
        self._diagnostics: Callable[[], dict[str, Any]] | None = getattr(driver, "diagnostics", None)
        self._flags: dict[str, Any] = {}
        self._fell: bool | None = None
        self._power: float | None = None
        self._last_panel = -math.inf
        self._snapshot_nan = np.full(len(controller.snapshot_names()), np.nan)
        self.result = LoopResult()

    # ------------------------------------------------------------------ signals

    def _on_signal(self) -> None:
        self._signals += 1

    def _install_signals(self, loop: asyncio.AbstractEventLoop) -> list[signal.Signals]:
        if not self.options.handle_signals:
            return []
        installed = []
        for sig in (signal.SIGINT, signal.SIGTERM):
            try:
                loop.add_signal_handler(sig, self._on_signal)
                installed.append(sig)
            except (ValueError, RuntimeError, NotImplementedError):  # not the main thread / platform
                pass
        return installed

    # ------------------------------------------------------------------ helpers

    def _log_time(self, step: int) -> float:
        if self.paced:
            return max(0.0, self._wall() - self._t0_wall)
        return step * self.step_s

    def _event(self, t: float, kind: str, data: dict[str, Any] | None = None) -> None:
        self._to_log("write_event", t, kind, data or {})

    def _to_log(self, method: str, *args: Any) -> None:
        """Write to the log; if that fails (disk full) keep the robot's safety first: remember the error,
        stop logging, and let the run end through the normal park (see :meth:`_walk`)."""
        if self.log is None:
            return
        try:
            getattr(self.log, method)(*args)
        except AmosError as exc:
            self.log = None
            self._log_error = exc

    async def _call(self, fn: Callable[..., Any], *args: Any) -> Any:
        """Call a driver method; in a paced run on the driver thread under the watchdog.

        Every call of a paced run goes to the same single worker thread, because some bodies are bound to
        the thread that opened them (the simulator's GL camera context). Anything a driver raises that is
        not a DriverError (a bug in a driver, a library error) becomes one, so the robot still parks and
        the log is still finished.
        """
        try:
            if self._executor is None:
                return fn(*args)
            future = asyncio.get_running_loop().run_in_executor(self._executor, fn, *args)
            self._inflight = future
            # shielded: on a timeout the call keeps running, and the park waits for it (see _park)
            return await asyncio.wait_for(asyncio.shield(future), timeout=self.loop_config.watchdog_s)
        except TimeoutError:
            name = getattr(fn, "__name__", "call")
            raise WatchdogTripped(
                f"watchdog: driver {name}() did not return within {self.loop_config.watchdog_s} s "
                f"({self.driver.info.name}: {self.driver.info.description or 'no details'})"
            ) from None
        except AmosError:
            raise
        except Exception as exc:  # noqa: BLE001 - see the docstring
            name = getattr(fn, "__name__", "call")
            raise DriverError(
                f"the {self.driver.info.name} driver failed in {name}(): {type(exc).__name__}: {exc}"
            ) from exc

    def _observe_body(self, gt: GroundTruth | None, sensors: SensorReading | None) -> None:
        """Track position, fall and energy for this step."""
        power: float | None = None
        if gt is not None:
            pos = np.asarray(gt.position_m, dtype=float)
            if self._start_pos is None and np.all(np.isfinite(pos)):
                self._start_pos = pos.copy()
                self._start_yaw = math.radians(gt.yaw_deg) if math.isfinite(gt.yaw_deg) else 0.0
            if self._pos is not None and np.all(np.isfinite(pos)):
                self._path += float(np.hypot(*(pos[:2] - self._pos[:2])))
            self._pos = pos
            self._fell = bool(self._fell) or bool(gt.fell)
            if math.isfinite(gt.power_w):
                power = gt.power_w
        if power is None and sensors is not None and math.isfinite(sensors.current_a):
            power = sensors.current_a * SUPPLY_VOLTAGE_V
        self._power = power
        if power is not None:
            self._energy += power * self.step_s
            self._energy_known = True

    def _distance(self) -> tuple[float | None, float | None]:
        if self._start_pos is None or self._pos is None:
            return None, None
        d = self._pos[:2] - self._start_pos[:2]
        heading = np.array([math.cos(self._start_yaw), math.sin(self._start_yaw)])
        return float(np.hypot(*d)), float(d @ heading)

    def _watch_driver_flags(self, t: float, step: int) -> None:
        """Log a ``driver_flags`` event when a body's per-channel health flags change (MBoard)."""
        if self._diagnostics is None:
            return
        flags = self._diagnostics().get("flags") or {}
        if flags != self._flags:
            self._event(
                t, "driver_flags", {"step": step, "flags": {str(k): str(v) for k, v in flags.items()}}
            )
            self._flags = dict(flags)

    def _apply_damage(self, t: float) -> None:
        while self._pending_damage and self._pending_damage[0].at_s <= t + 1e-9:
            spec = self._pending_damage.pop(0)
            self.driver.set_joint_fault(spec.motor, spec.fault)
            self._event(
                self._log_time(self.result.steps),
                "damage",
                {"motor": spec.motor, "fault": spec.fault.value, "spec": spec.text},
            )

    def _progress(self, step: int, t: float, phase: str, force: bool = False) -> None:
        if self.on_progress is None:
            return
        now = self._wall()
        if not force and now - self._last_panel < self.loop_config.panel_interval_s:
            return
        self._last_panel = now
        distance, _ = self._distance()
        speed = None if distance is None or t <= 0 else distance / t
        mission = self.behaviour.mission
        seg = mission.segment if mission is not None else None
        self.on_progress(
            Progress(
                step=step,
                t=t,
                wall_s=now - self._t0_wall,
                drive=self.behaviour.current,
                distance_m=distance,
                speed_m_s=speed,
                power_w=self._power,
                searching=list(self.reflexes.searching),
                elevation=list(self.reflexes.elevation),
                segment=None if seg is None else (seg.name or f"segment {mission.index + 1}"),
                phase=phase,
            )
        )

    # ------------------------------------------------------------------ the run

    async def _walk(self) -> None:
        """Steps until the run ends; sets ``result.ended`` (raises DriverError/WatchdogTripped on failure)."""
        res = self.result
        step = 0
        self._faults_in_row = 0
        duration = self.options.duration_s
        while True:
            await self.pacer.begin_step()
            t_body = step * self.step_s
            if self._signals:
                res.ended, res.interrupted = Ended.INTERRUPTED, True
                return
            if duration is not None and t_body >= duration - 1e-9:
                res.ended = Ended.DURATION
                return
            self._apply_damage(t_body)
            t_log = self._log_time(step)
            try:
                sensors: SensorReading = await self._call(self.driver.read)
            except DriverFault as exc:
                self._fault(exc, "read", step, t_log)
                if self._have_command:
                    await self._hold()
                step += 1
                res.steps = step
                continue
            self._watch_driver_flags(t_log, step)
            gt = self.driver.ground_truth()
            position = None if gt is None else np.asarray(gt.position_m, dtype=float)
            label = None
            if self.terrain is not None:
                if sensors.camera is not None:
                    self.terrain.submit(sensors.camera)
                label = self.terrain.label()
                raw = self.terrain.raw_label()
                if raw is not None and raw[2] != self._terrain_raw_t:  # one event per classified frame
                    self._terrain_raw_t = raw[2]
                    self._event(
                        t_log,
                        "terrain_label",
                        {
                            "step": step,
                            "class": raw[0],
                            "confidence": raw[1],
                            "frame_t": raw[2],
                            "stable": label,
                        },
                    )
                if label != self._terrain_label:
                    self._event(t_log, "terrain", {"step": step, "from": self._terrain_label, "to": label})
                    self._terrain_label = label
            drive, events = self.behaviour.update(t_body, position, label)
            mission = self.behaviour.mission
            if mission is not None and mission.finished:
                res.ended = Ended.MISSION
                return
            for ev in events:
                data = dict(ev.data)
                data["step"] = step
                self._event(t_log, ev.kind, data)
            if any(ev.kind == "drive" for ev in events):
                apply_drive(self.controller, drive)
            proposed = self.controller.step(sensors)
            values = limit_command(proposed.values, self._last, self._lower, self._upper)
            # the snapshot is for the log and the panel; a replay check needs neither
            snapshot = self.controller.snapshot_values() if self._want_snapshot else None
            command = MotorCommand(values)
            try:
                await self._call(self.driver.write, command)
                self._faults_in_row = 0
            except DriverFault as exc:
                self._fault(exc, "write", step, t_log)
            self._last = values
            self._have_command = True
            if snapshot is not None:
                self._to_log("write_step", step, t_log, sensors, command, snapshot)
                if sensors.camera is not None:
                    self._to_log("write_frame", t_log, sensors.camera)
            if self._log_error is not None:
                raise self._log_error
            onsets = self.controller.events()
            self.reflexes.update(snapshot, onsets)
            for kind, leg in onsets:
                self._event(t_log, kind, {"step": step, "leg": leg})
            fell_before = bool(self._fell)
            self._observe_body(gt, sensors)
            step += 1
            res.steps = step
            res.drive = drive
            self._progress(step, step * self.step_s, "walking")
            if self._fell and not fell_before:
                self._event(t_log, "fell", {"step": step - 1})
                if self.loop_config.stop_on_fall:
                    res.ended = Ended.FELL
                    return
            if self.options.until is not None and self.options.until():
                res.ended = Ended.CONDITION
                return

    def _fault(self, exc: DriverFault, where: str, step: int, t_log: float) -> None:
        """Count and log a driver fault; one over ``loop.fault_limit`` in a row ends the run (DriverError
        carrying the driver's own message: port, step, last good step...)."""
        self._faults_in_row += 1
        self.result.faults += 1
        self._event(t_log, "fault", {"step": step, "where": where, "message": exc.message})
        limit = self.loop_config.fault_limit
        n = self._faults_in_row
        if n > limit:
            raise DriverError(
                f"{exc.message} ({n} driver faults in a row, over loop.fault_limit = {limit})"
            ) from None

    async def _hold(self) -> None:
        """After a failed read, send the last command again (a simulator advances by one step)."""
        with contextlib.suppress(DriverFault):
            await self._call(self.driver.write, MotorCommand(self._last.copy()))

    async def _park(self) -> Parked:
        """Ease to the park pose; 'completed', 'aborted' (another signal) or 'failed'."""
        signals_at_start = self._signals
        if self._inflight is not None and not self._inflight.done():
            # a stalled call (the watchdog's cause) still owns the driver thread: give it the park time
            try:
                grace = self.safety.park_time_s
                await asyncio.wait_for(asyncio.shield(self._inflight), timeout=grace)
            except TimeoutError:
                self._event(self._log_time(self.result.steps), "park_failed", {"message": "driver hung"})
                return Parked.FAILED
            except Exception:  # noqa: BLE001 - the stalled call's own outcome no longer matters
                pass
        target = park_pose_values(self.safety.park)
        n = park_steps(self.safety.park_time_s, self.step_s)
        step = self.result.steps
        self._event(self._log_time(step), "park", {"step": step, "steps": n})
        try:
            for command in park_trajectory(self._last, target, n):
                await self.pacer.begin_step()
                if self._signals > signals_at_start:
                    self._event(self._log_time(step), "park_aborted", {"step": step})
                    return Parked.ABORTED
                try:
                    sensors = await self._call(self.driver.read)
                except EndOfStream:
                    raise
                except (DriverError, WatchdogTripped):
                    # a lost link may still accept writes: park blind rather than not at all
                    sensors = SensorReading.missing(step * self.step_s)
                await self._call(self.driver.write, command)
                self._last = command.values
                t_log = self._log_time(step)
                self._to_log("write_step", step, t_log, sensors, command, self._snapshot_nan)
                self._observe_body(self.driver.ground_truth(), sensors)
                step += 1
                self._progress(step, step * self.step_s, "parking")
        except EndOfStream:
            return Parked.SKIPPED
        except (DriverError, WatchdogTripped) as exc:
            self._event(self._log_time(step), "park_failed", {"step": step, "message": exc.message})
            return Parked.FAILED
        return Parked.COMPLETED

    async def run_async(self) -> LoopResult:
        res = self.result
        loop = asyncio.get_running_loop()
        installed = self._install_signals(loop)
        self._t0_wall = self._wall()
        opened = False
        try:
            try:
                await self._call(self.driver.open)
                opened = True
                await self._call(self.driver.start)
                self._observe_body(self.driver.ground_truth(), None)
                self._energy, self._energy_known, self._path = 0.0, False, 0.0
                self.pacer.start()
                await self._walk()
            except EndOfStream:
                res.ended = Ended.END_OF_STREAM
            except (DriverError, WatchdogTripped) as exc:
                res.ended = Ended.WATCHDOG if isinstance(exc, WatchdogTripped) else Ended.FAULT
                res.error = exc
                data = {"step": res.steps, "message": exc.message}
                self._event(self._log_time(res.steps), res.ended.value, data)
            except AmosError as exc:  # the log failed (LogError), or a request the body refused
                res.ended = Ended.ERROR
                res.error = exc
            if opened and self.options.park and self._have_command and res.ended != Ended.END_OF_STREAM:
                res.parked = await self._park()
            if opened:
                try:
                    await self._call(self.driver.stop)
                except (DriverError, WatchdogTripped) as exc:
                    if res.error is None:
                        res.error = exc
        except AmosError as exc:  # e.g. an unsupported damage request
            res.ended = Ended.ERROR
            res.error = exc
        finally:
            try:
                await self._call(self.driver.close)
            except (DriverError, WatchdogTripped) as exc:
                res.error = res.error or exc
            if self._executor is not None:
                self._executor.shutdown(wait=False)
            for sig in installed:
                loop.remove_signal_handler(sig)
        res.wall_s = self._wall() - self._t0_wall
        res.duration_s = res.steps * self.step_s
        res.distance_m, res.forward_m = self._distance()
        res.path_m = self._path if self._start_pos is not None else None
        res.energy_j = self._energy if self._energy_known else None
        res.fell = self._fell
        res.searching_events = dict(self.reflexes.onsets["searching_onset"])
        res.elevation_events = dict(self.reflexes.onsets["elevation_onset"])
        res.cadence = self.pacer.stats.report().as_dict()
        res.interrupted = res.interrupted or self._signals > 0
        return res

    def run(self) -> LoopResult:
        """Run to the end in a fresh event loop (the CLI's entry point)."""
        return asyncio.run(self.run_async())
