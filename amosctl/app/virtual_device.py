"""Serving a virtual device (the MBoard's, a servo bus's) on a pseudo-terminal until told to stop: the part
``mboard-sim`` and ``bus-sim`` share (:mod:`amosctl.app.mboard`, :mod:`amosctl.app.bus`)."""

from __future__ import annotations

import signal
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from amosctl.drivers.base import Driver
    from amosctl.drivers.pty_device import PtyDevice


@contextmanager
def stop_on_signals(
    signals: tuple[signal.Signals, ...] = (signal.SIGINT, signal.SIGTERM),
) -> Iterator[Callable[[], bool]]:
    """A ``should_stop`` that turns true at Ctrl-C or SIGTERM (instead of raising), for
    :func:`serve_on_pty`; the previous handlers come back on exit."""
    stop = {"now": False}

    def _stop(signum: int, frame: object) -> None:
        stop["now"] = True

    previous = {s: signal.signal(s, _stop) for s in signals}
    try:
        yield lambda: stop["now"]
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


def serve_on_pty(
    device: PtyDevice,
    body: Driver,
    should_stop: Callable[[], bool],
    on_ready: Callable[[str], None] | None,
) -> dict[str, Any]:
    """Open and start ``body``, open ``device`` on it, call ``on_ready(pty_path)``, serve until
    ``should_stop()`` or a fault; the device's summary, taken while the body is still open (it holds the
    ground truth). Both are closed however it ends (``mboard-sim``, ``bus-sim``)."""
    try:
        body.open()
        body.start()
        path = device.open()
        if on_ready is not None:
            on_ready(path)
        device.serve(should_stop)
        device.close()
        return device.summary()
    finally:
        device.close()
        body.close()
