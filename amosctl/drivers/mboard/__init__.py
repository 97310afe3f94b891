"""The real robot over the MBoard serial board, and a virtual MBoard that speaks the same bytes.

* :mod:`.wiring`: the channel map, scalings and timing as data (:class:`MBoardConfig`); how many failed
  steps end a run is the loop's ``loop.fault_limit``.
* :mod:`.protocol`: the frames and both directions of every scaling, pure.
* :mod:`.driver`: :class:`MBoardDriver`, the driver contract over pyserial.
* :mod:`.virtual`: :class:`VirtualMBoard`, a pty answering the protocol from a simulated body.

The names below load their module on first use, so a profile can embed the ``[mboard]`` section
(:mod:`.wiring`) without importing pyserial: the control loop and ``--help`` stay free of it.
"""

from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from amosctl.drivers.mboard.driver import MBoardDriver, MBoardLinkLost
    from amosctl.drivers.mboard.protocol import DecodedReply, FrameError, MBoardCodec, ReplyDecoder
    from amosctl.drivers.mboard.virtual import FaultPlan, VirtualMBoard
    from amosctl.drivers.mboard.wiring import MBoardConfig, load_mboard_config, shipped_wirings

_LAZY = {
    "DecodedReply": "amosctl.drivers.mboard.protocol",
    "FaultPlan": "amosctl.drivers.mboard.virtual",
    "FrameError": "amosctl.drivers.mboard.protocol",
    "MBoardCodec": "amosctl.drivers.mboard.protocol",
    "MBoardConfig": "amosctl.drivers.mboard.wiring",
    "MBoardDriver": "amosctl.drivers.mboard.driver",
    "MBoardLinkLost": "amosctl.drivers.mboard.driver",
    "ReplyDecoder": "amosctl.drivers.mboard.protocol",
    "VirtualMBoard": "amosctl.drivers.mboard.virtual",
    "load_mboard_config": "amosctl.drivers.mboard.wiring",
    "shipped_wirings": "amosctl.drivers.mboard.wiring",
}

__all__ = [
    "DecodedReply",
    "FaultPlan",
    "FrameError",
    "MBoardCodec",
    "MBoardConfig",
    "MBoardDriver",
    "MBoardLinkLost",
    "ReplyDecoder",
    "VirtualMBoard",
    "load_mboard_config",
    "shipped_wirings",
]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(import_module(_LAZY[name]), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
