"""How the loop calls its driver: directly in a free-running run, on one driver thread under the watchdog
in a paced one.

In a paced run wall time moves the body, so a driver call that hangs must not hang the loop: every call
goes to a single worker thread and the loop waits at most ``loop.watchdog_s`` for it. One thread, always
the same, because some bodies are bound to the thread that opened them (the simulator's GL camera
context). In a free-running run wall time has no effect on the body, so calls are plain calls.

The watchdog measures a call's own time: when the loop's thread was not running during the wait (the
process was stopped or starved: :class:`~amosctl.runtime.stall.StallMonitor` saw the pause), that time
is the process's, not the driver's, and is not counted. The loop reports the pause as a stall; a driver
that really hangs still trips the watchdog once its own time is over ``loop.watchdog_s``.
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from typing import Any

from amosctl.drivers.base import Driver, DriverError
from amosctl.errors import AmosError
from amosctl.runtime.stall import StallMonitor


class WatchdogTripped(AmosError):
    """A real-time step stalled beyond the watchdog limit."""


class DriverCalls:
    """Calls into one driver; every failure comes out as an :class:`AmosError` (DriverError or
    :class:`WatchdogTripped`), so the robot still parks and the log is still finished."""

    def __init__(
        self, driver: Driver, *, threaded: bool, watchdog_s: float, stalls: StallMonitor | None = None
    ) -> None:
        self._driver = driver
        self._watchdog_s = watchdog_s
        self._stalls = stalls
        """Where the loop's own pauses are seen; None: every second of a wait is the driver's."""
        self._executor = (
            ThreadPoolExecutor(max_workers=1, thread_name_prefix="amosctl-driver") if threaded else None
        )
        self._inflight: asyncio.Future[Any] | None = None

    async def __call__(self, fn: Callable[..., Any], *args: Any) -> Any:
        """``fn(*args)``; anything it raises that is not an AmosError (a bug in a driver, a library
        error) becomes a DriverError naming the driver and the method."""
        try:
            if self._executor is None:
                return fn(*args)
            future = asyncio.get_running_loop().run_in_executor(self._executor, fn, *args)
            self._inflight = future
            return await self._wait(future, fn)
        except AmosError:
            raise
        except Exception as exc:  # see the docstring
            raise DriverError(
                f"the {self._driver.info.name} driver failed in {_name(fn)}(): {type(exc).__name__}: {exc}"
            ) from exc

    async def _wait(self, future: asyncio.Future[Any], fn: Callable[..., Any]) -> Any:
        """The call's result, or WatchdogTripped once the call's own time (the wait less the time the
        process itself was not running) is over ``loop.watchdog_s``."""
        start = None if self._stalls is None else self._stalls.now()
        paused = 0.0
        budget = self._watchdog_s
        while True:
            try:
                # shielded: on a timeout the call keeps running, and the park waits for it (see settle)
                return await asyncio.wait_for(asyncio.shield(future), timeout=budget)
            except TimeoutError:
                if self._stalls is None or start is None:
                    break
                paused = self._stalls.paused_since(start)
                own = self._stalls.now() - start - paused
                if own >= self._watchdog_s:
                    break
                if future.done():  # it returned in time, the process was not running to see it
                    return future.result()
                budget = self._watchdog_s - own
        info = self._driver.info
        besides = f", not counting {paused:.2f} s in which this process did not run" if paused else ""
        raise WatchdogTripped(
            f"watchdog: driver {_name(fn)}() did not return within {self._watchdog_s} s{besides} "
            f"({info.name}: {info.description or 'no details'})"
        )

    async def settle(self, grace_s: float) -> bool:
        """Wait up to ``grace_s`` for a call the watchdog gave up on; False if it still owns the thread."""
        if self._inflight is None or self._inflight.done():
            return True
        try:
            await asyncio.wait_for(asyncio.shield(self._inflight), timeout=grace_s)
        except TimeoutError:
            return False
        except Exception:  # noqa: BLE001 - the stalled call's own outcome no longer matters
            pass
        return True

    def shutdown(self) -> None:
        """Let the driver thread go (without waiting for a hung call)."""
        if self._executor is not None:
            self._executor.shutdown(wait=False)


def _name(fn: Callable[..., Any]) -> str:
    return getattr(fn, "__name__", "call")
