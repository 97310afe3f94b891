"""The CPG-based control run open loop, no body: the use case behind ``amosctl cpg``.

Foot contacts are missing (taken as expected), so the pattern is the pure CPG-based one; the result is
the CPG period, swing and stance durations and each leg's swing-onset phase relative to
:data:`~amosctl.runtime.controller.gait.REFERENCE_LEG` (hind right).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from amosctl.errors import AmosError

if TYPE_CHECKING:
    from amosctl.runtime.controller.gait import GaitReport


@dataclass(frozen=True, slots=True)
class OpenLoopCpg:
    """The measured gait and how it was generated."""

    mode: str
    """``so2`` (the MI-driven oscillator) or ``chaotic``."""
    report: GaitReport
    """Period, swing/stance, phases and the swing flags of the analysed window (for a gait diagram)."""
    step_s: float

    def as_dict(self) -> dict[str, Any]:
        """The result as ``cpg --json`` prints it."""
        r = self.report
        return {
            "mode": self.mode,
            "mi": None if self.mode == "chaotic" else r.mi,  # the chaotic network has no MI
            "steps": r.steps,
            "period_steps": r.period_steps,
            "frequency_hz": r.frequency_hz,
            "swing_steps": r.swing_steps,
            "stance_steps": r.stance_steps,
            "phase": r.phase,
        }


def open_loop_cpg(mi: float = 0.19, steps: int = 400, *, chaotic: bool = False) -> OpenLoopCpg:
    """Run the controller ``steps`` steps open loop at modulatory input ``mi`` (ignored when chaotic).

    Raises ConfigError for an MI out of range (``controller.cpg.mi``), AmosError when the run is too
    short or not periodic enough to measure the gait."""
    from amosctl.robot import DEFAULT_STEP_S
    from amosctl.runtime.controller.config import ControllerConfig
    from amosctl.runtime.controller.gait import GaitError, open_loop_gait
    from amosctl.tomlconfig import validate

    cpg_section = {"mi": mi, "mode": "chaotic" if chaotic else "so2"}
    config = validate(ControllerConfig, {"cpg": cpg_section}, prefix="controller")
    try:
        report = open_loop_gait(config, steps, DEFAULT_STEP_S)
    except GaitError as exc:
        raise AmosError(str(exc)) from None
    return OpenLoopCpg(mode=config.cpg.mode, report=report, step_s=DEFAULT_STEP_S)
