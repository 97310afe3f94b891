"""Stalls: the times the control loop's own thread did not run, told apart from a slow driver.

In a paced run the legs hold the last command until the next one is sent. If the process is stopped
(``kill -STOP``, a debugger, a suspended machine) or starved of CPU, no command is sent for that long, but
nothing else notices: the pacer counts one overrun, and if the pause lands inside a driver call the
watchdog blames the driver, which was fine. :class:`StallMonitor` sees such a pause for what it is.

How: a heartbeat on the loop's event loop (:meth:`StallMonitor.run`, every :data:`HEARTBEAT_S`) and the
loop itself call :meth:`StallMonitor.beat`, which reads the loop's monotonic clock. While the loop waits
(for a deadline, or for a driver call on the driver thread) the event loop is idle and the heartbeat keeps
the beats :data:`HEARTBEAT_S` apart; a gap of :data:`PAUSE_FLOOR_S` or more between two beats means the
loop's thread did not run for that long. The process CPU time spent during the gap says why
(:attr:`Pause.cause`): next to none, the process was not running at all (``paused``: stopped, suspended
or starved); about the gap or more, it was busy and held the loop's thread (``busy``: a long computation,
or a driver call that holds the GIL). A driver blocked in a system call (a serial read) releases the GIL,
so the heartbeat goes on and it is not a stall: that is the watchdog's case.

The loop reports a gap of ``safety.stall_s`` or more as a ``stall`` event and applies
``safety.on_stall``; the driver calls (:mod:`amosctl.runtime.driver_calls`) subtract the ``paused`` time
within a call from the call's own time before the watchdog may blame the driver. See
``docs/safety.md#stalls``.
"""

from __future__ import annotations

import asyncio
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

from amosctl.errors import AmosError

HEARTBEAT_S = 0.01
"""Heartbeat period (s): small against :data:`PAUSE_FLOOR_S`, cheap (one clock read per beat)."""

PAUSE_FLOOR_S = 0.05
"""Shortest gap between beats recorded as a pause (s): well above a beat's lateness on a loaded machine
(a controller step, a log flush and the pacer's precise final sleep block the thread a few ms)."""

PAUSED_CPU_FRACTION = 0.5
"""A gap in which the process used less CPU time than this fraction of it was a process not running."""

StallCause = Literal["paused", "busy"]


class Stalled(AmosError):
    """A stall ended the run (``safety.on_stall = "park"``): the robot was parked. Exit code 1, as for a
    watchdog or a driver fault: the run could not go on once the body moved; ``ended`` tells them apart."""


@dataclass(frozen=True, slots=True)
class Pause:
    """One gap between two beats of the loop's thread."""

    start: float
    """Clock time of the last beat before the gap (s)."""
    end: float
    """Clock time of the first beat after it (s)."""
    cpu_s: float
    """Process CPU time spent during the gap, all threads (s)."""

    @property
    def length_s(self) -> float:
        return self.end - self.start

    @property
    def cause(self) -> StallCause:
        """``paused``: the process hardly ran (stopped, suspended, starved); ``busy``: it ran, but something
        held the loop's thread."""
        return "paused" if self.cpu_s < PAUSED_CPU_FRACTION * self.length_s else "busy"

    def as_event(self) -> dict[str, float | str]:
        """The ``stall`` event's data (the loop adds the step and the policy)."""
        return {"length_s": round(self.length_s, 4), "cause": self.cause, "cpu_s": round(self.cpu_s, 4)}


class StallMonitor:
    """Beats of the loop's thread on its monotonic clock, and the pauses between them.

    Every method runs on the loop's thread (the event loop): no locking.
    """

    def __init__(
        self,
        now: Callable[[], float],
        *,
        cpu: Callable[[], float] = time.process_time,
        floor_s: float = PAUSE_FLOOR_S,
        history: int = 256,
    ) -> None:
        self._now, self._cpu, self._floor = now, cpu, floor_s
        self._last = now()
        self._last_cpu = cpu()
        self._history: deque[Pause] = deque(maxlen=history)
        """Recent pauses, for :meth:`paused_since` (a driver call spans a few at most)."""
        self._unseen: list[Pause] = []
        """Pauses not yet handed out by :meth:`take`."""

    def start(self) -> None:
        """Beat without recording the gap: from here on gaps count (opening a body may take seconds)."""
        self._last, self._last_cpu = self._now(), self._cpu()
        self._unseen.clear()

    def beat(self) -> None:
        """The loop's thread is running now; a long gap since the last beat is recorded."""
        t, c = self._now(), self._cpu()
        if t - self._last >= self._floor:
            pause = Pause(self._last, t, max(0.0, c - self._last_cpu))
            self._history.append(pause)
            self._unseen.append(pause)
        self._last, self._last_cpu = t, c

    def take(self, min_s: float) -> list[Pause]:
        """The pauses of at least ``min_s`` since the last call (beats first); shorter ones are dropped
        from this list (they stay in the history for :meth:`paused_since`)."""
        self.beat()
        out = [p for p in self._unseen if p.length_s >= min_s]
        self._unseen.clear()
        return out

    def paused_since(self, since: float) -> float:
        """Seconds since clock time ``since`` in which the process was not running (``paused`` pauses
        only: a busy process, e.g. a driver holding the GIL, is the driver's time)."""
        self.beat()
        return sum(
            max(0.0, p.end - max(p.start, since))
            for p in self._history
            if p.cause == "paused" and p.end > since
        )

    def now(self) -> float:
        """The clock the beats are on."""
        return self._now()

    async def run(self, interval_s: float = HEARTBEAT_S) -> None:
        """The heartbeat: beat every ``interval_s`` until cancelled."""
        while True:
            await asyncio.sleep(interval_s)
            self.beat()
