"""The real robot over the MBoard serial board, and a virtual MBoard that speaks the same bytes.

* :mod:`.wiring`: the channel map, scalings and timing as data (:class:`MBoardConfig`); how many failed
  steps end a run is the loop's ``loop.fault_limit``.
* :mod:`.protocol`: the frames and both directions of every scaling, pure.
* :mod:`.driver`: :class:`MBoardDriver`, the driver contract over pyserial.
* :mod:`.virtual`: :class:`VirtualMBoard`, a pty answering the protocol from a simulated body.

Importing this package imports pyserial but not MuJoCo.
"""

from amosctl.drivers.mboard.driver import MBoardDriver, MBoardLinkLost
from amosctl.drivers.mboard.protocol import DecodedReply, FrameError, MBoardCodec, ReplyDecoder
from amosctl.drivers.mboard.virtual import FaultPlan, VirtualMBoard
from amosctl.drivers.mboard.wiring import MBoardConfig, load_mboard_config, shipped_wirings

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
