"""Loop pacing on monotonic deadlines, and the cadence statistics a run reports.

Step ``k`` is due at ``t0 + k * period``: deadlines come from one origin, so sleep error never accumulates
(no drift). A step that ends after the next deadline is an *overrun*; the next step then starts at once,
and if whole periods were missed the schedule skips them instead of bursting to catch up (a robot must
not get a volley of stale commands). Overruns are counted, and the period between step starts is kept so
the run can report median / p99 / max instead of per-tick warnings.

Time comes from a :class:`Clock`, so tests drive the pacer with :class:`ManualClock` and get exact,
load-independent numbers. :class:`MonotonicClock` is the real one: it sleeps on the event loop for the
coarse part of a wait and finishes with a precise blocking sleep, because asyncio's selector rounds its
timeout to whole milliseconds (epoll), which alone would put the p99 period error near 1 ms.
"""

from __future__ import annotations

import asyncio
import math
import time
from array import array
from dataclasses import dataclass
from typing import Protocol

import numpy as np


class Clock(Protocol):
    """Monotonic time in seconds and a way to wait for a moment on it."""

    def now(self) -> float:
        """Seconds on a monotonic clock (arbitrary origin)."""
        ...

    async def sleep_until(self, deadline: float) -> None:
        """Return at (or just after) ``deadline``; return at once if it has passed, or early when
        :meth:`wake` is called."""
        ...

    def wake(self) -> None:
        """End the current wait now, or the next one at once if none is running (a signal handler calls
        it: a Ctrl-C must not wait out a long period, e.g. ``replay --rate 0.01``'s 3.7 s)."""
        ...


class MonotonicClock:
    """The real clock: ``time.monotonic`` with an event-loop sleep then a precise final sleep."""

    def __init__(self, fine_wait_s: float) -> None:
        self.fine_wait_s = fine_wait_s
        self._woken: asyncio.Event | None = None
        self._wake_pending = False

    def now(self) -> float:
        return time.monotonic()

    def wake(self) -> None:
        self._wake_pending = True
        if self._woken is not None:
            self._woken.set()

    async def sleep_until(self, deadline: float) -> None:
        if self._wake_pending:  # one wake ends one wait: the park that follows is paced again
            self._wake_pending = False
            return
        remaining = deadline - time.monotonic()
        if remaining > self.fine_wait_s:
            self._woken = asyncio.Event()
            try:
                await asyncio.wait_for(self._woken.wait(), remaining - self.fine_wait_s)
            except TimeoutError:
                pass
            finally:
                self._woken = None
            if self._wake_pending:
                self._wake_pending = False
                return
            remaining = deadline - time.monotonic()
        if remaining > 0:
            # Blocks the event loop for at most fine_wait_s; the loop task is the only one on it.
            time.sleep(remaining)


class ManualClock:
    """A clock that moves only when told: ``advance`` simulates work, sleeping jumps to the deadline."""

    def __init__(self, start: float = 0.0) -> None:
        self.t = start
        self.sleeps: list[float] = []
        """Every deadline slept to, for assertions."""
        self.wakes = 0
        """Calls of :meth:`wake` (a manual clock never really waits, so there is nothing to end)."""

    def now(self) -> float:
        return self.t

    def advance(self, dt: float) -> None:
        """Let ``dt`` seconds pass (the work of a step)."""
        if dt < 0:
            raise ValueError("time cannot go backwards")
        self.t += dt

    def wake(self) -> None:
        self.wakes += 1

    async def sleep_until(self, deadline: float) -> None:
        self.sleeps.append(deadline)
        self.t = max(self.t, deadline)
        await asyncio.sleep(0)


@dataclass(frozen=True, slots=True)
class CadenceReport:
    """Cadence statistics of one run, in milliseconds (NaN when fewer than two steps ran)."""

    nominal_ms: float | None
    """The paced period, or None when the loop ran as fast as possible."""
    period_median_ms: float
    period_p99_ms: float
    period_max_ms: float
    deviation_p99_ms: float
    """p99 of |period - nominal| (the jitter figure); NaN when not paced."""
    overruns: int
    steps: int

    def as_dict(self) -> dict[str, float | int | None]:
        """JSON-ready (NaN becomes None), times rounded to the microsecond."""

        def ms(x: float | None) -> float | None:
            return None if x is None or not math.isfinite(x) else round(x, 3)

        return {
            "nominal_ms": ms(self.nominal_ms),
            "period_median_ms": ms(self.period_median_ms),
            "period_p99_ms": ms(self.period_p99_ms),
            "period_max_ms": ms(self.period_max_ms),
            "deviation_p99_ms": ms(self.deviation_p99_ms),
            "overruns": self.overruns,
        }


class CadenceStats:
    """Collects the time between consecutive step starts."""

    def __init__(self, nominal_s: float | None) -> None:
        self.nominal_s = nominal_s
        self._periods = array("d")
        self._last: float | None = None
        self.overruns = 0
        self.steps = 0

    def tick(self, t: float) -> None:
        """Record a step start at monotonic time ``t``."""
        if self._last is not None:
            self._periods.append(t - self._last)
        self._last = t
        self.steps += 1

    def report(self) -> CadenceReport:
        periods = np.frombuffer(self._periods, dtype=np.float64) * 1e3 if self._periods else np.empty(0)
        nominal_ms = None if self.nominal_s is None else self.nominal_s * 1e3
        if periods.size == 0:
            nan = math.nan
            return CadenceReport(nominal_ms, nan, nan, nan, nan, self.overruns, self.steps)
        deviation = math.nan if nominal_ms is None else float(np.percentile(np.abs(periods - nominal_ms), 99))
        return CadenceReport(
            nominal_ms=nominal_ms,
            period_median_ms=float(np.median(periods)),
            period_p99_ms=float(np.percentile(periods, 99)),
            period_max_ms=float(periods.max()),
            deviation_p99_ms=deviation,
            overruns=self.overruns,
            steps=self.steps,
        )


class Pacer:
    """Starts steps on a fixed grid ``t0 + k * period`` of a :class:`Clock`.

    Call :meth:`start` once, then :meth:`begin_step` at the top of every step; it waits for the step's
    deadline (the first step starts at once) and records the cadence.
    """

    def __init__(self, period_s: float, clock: Clock) -> None:
        if not period_s > 0:
            raise ValueError("period must be > 0")
        self.period_s = period_s
        self.clock = clock
        self.stats = CadenceStats(period_s)
        self._t0 = 0.0
        self._k = -1

    def start(self) -> None:
        """Anchor the grid at the clock's current time."""
        self._t0 = self.clock.now()
        self._k = -1

    @property
    def overruns(self) -> int:
        return self.stats.overruns

    async def begin_step(self) -> float:
        """Wait for the next slot; return the monotonic start time of this step."""
        self._k += 1
        deadline = self._t0 + self._k * self.period_s
        now = self.clock.now()
        if self._k > 0 and now > deadline:
            # The previous step ran past this slot: start now, and skip any slots missed entirely so
            # the step after this one lands back on the grid.
            self.stats.overruns += 1
            missed = math.floor((now - deadline) / self.period_s)
            self._k += missed
        else:
            await self.clock.sleep_until(deadline)
            now = self.clock.now()
        self.stats.tick(now)
        return now


class FreeRunner:
    """The as-fast-as-possible counterpart of :class:`Pacer`: no waits, the same statistics."""

    def __init__(self, clock: Clock) -> None:
        self.clock = clock
        self.stats = CadenceStats(None)
        self.period_s = None

    def start(self) -> None:
        pass

    @property
    def overruns(self) -> int:
        return 0

    async def begin_step(self) -> float:
        # Yield once per step so signal handlers (Ctrl-C) and other tasks get to run.
        await asyncio.sleep(0)
        now = self.clock.now()
        self.stats.tick(now)
        return now
