"""The gait a logged run walked, from its foot contacts: the use case behind ``amosctl gait``.

The log is read with the hardened reader (a damaged or truncated log is one clear error). The window
analysed skips the start-up transient (by default the controller's own settle time: delay lines filled,
then 1.5 CPG periods, as ``amosctl cpg`` skips it) and stops where the final park begins. The stance rule
is the profile's own foot-contact preprocessing, read from the log, so the analysis sees the stance the
controller saw. The measurement itself is :func:`amosctl.analysis.gait.analyse_contacts`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from amosctl.errors import AmosError

if TYPE_CHECKING:
    from amosctl.analysis.gait import ContactThreshold, GaitAnalysis
    from amosctl.runtime.controller.config import ControllerConfig, PreprocessingConfig


@dataclass(frozen=True, slots=True)
class GaitResult:
    """The measured gait of one log window."""

    log: str
    mi: float | None
    """The MI of the window (None when the log has no controller signal for it)."""
    skip_s: float
    """Log time skipped at the start (the start-up transient)."""
    start_t: float
    end_t: float
    """The analysed window, log times in seconds (``end_t`` is where the park began, or the last step)."""
    analysis: GaitAnalysis

    def as_dict(self) -> dict[str, Any]:
        """The result as ``amosctl gait --json`` prints it."""
        return {
            "log": self.log,
            "mi": self.mi,
            "skip_s": round(self.skip_s, 4),
            "start_t": round(self.start_t, 4),
            "end_t": round(self.end_t, 4),
            **self.analysis.as_dict(),
        }


def contact_threshold(config: PreprocessingConfig) -> ContactThreshold:
    """The controller's foot-contact rule as numbers (the same conversion as
    ``runtime.controller.preprocessing.FootContactNeurons``: u = 1 - 2x > threshold means no contact)."""
    from amosctl.analysis.gait import ContactThreshold

    return ContactThreshold(
        air_below=0.5 - 0.5 * config.fc_binary_threshold,
        input_weight=config.fc_input_weight,
        recurrent_weight=config.fc_recurrent_weight,
    )


def _logged_config(run: dict[str, str], log: Path) -> ControllerConfig:
    """The controller configuration the run used: the profile stored in the log, read the one way every
    use case reads it (bounded, validated; a ConfigError names the log), or the defaults if it has none."""
    from amosctl.app.compose import profile_from_log
    from amosctl.runtime.controller.config import ControllerConfig

    if not run.get("profile_json"):  # a log of another writer: the default stance rule
        return ControllerConfig()
    profile, _ = profile_from_log(run, str(log))
    return profile.controller


def analyse_gait(
    log_path: str | Path, *, skip_s: float | None = None, until_s: float | None = None
) -> GaitResult:
    """Measure the gait of the log at ``log_path`` from its foot contacts.

    ``skip_s``: log seconds to skip at the start (default: the controller's settle time at the logged MI);
    ``until_s``: stop at this log time (default: where the final park begins). Raises
    :class:`~amosctl.runtime.log.LogError` for an unreadable log and AmosError for a window that cannot
    be analysed (no steps, no contacts, MI changing inside it).
    """
    import numpy as np

    from amosctl.analysis.gait import analyse_contacts
    from amosctl.analysis.phase import zero_crossing_period
    from amosctl.robot import DEFAULT_STEP_S
    from amosctl.runtime.controller.gait import settle_steps
    from amosctl.runtime.log import open_log

    for name, value in (("skip", skip_s), ("until", until_s)):
        if value is not None and not (math.isfinite(value) and value >= 0.0):
            raise AmosError(f"--{name} must be a non-negative number of seconds, got {value}")
    path = Path(log_path)
    reader = open_log(path)
    config = _logged_config(reader.run, path)
    step_s = float(reader.run.get("step_s") or DEFAULT_STEP_S)
    park = reader.park_step()
    steps = [s for s in reader.steps() if park is None or s.step < park]
    if not steps:
        raise AmosError(f"{path}: the log has no walking steps to analyse")
    times = np.array([s.t for s in steps])
    cpg = np.array([s.snapshot.get("cpg.C1", math.nan) for s in steps])
    mis = np.array([s.snapshot.get("mi", math.nan) for s in steps])
    if skip_s is None:
        period = zero_crossing_period(cpg[np.isfinite(cpg)])
        skip_s = settle_steps(config, period) * step_s if period is not None else 0.0
    end = until_s if until_s is not None else math.inf
    window = (times >= times[0] + skip_s) & (times <= end)
    if not window.any():
        raise AmosError(
            f"{path}: nothing left to analyse between {skip_s:.2f} s and the end "
            f"({times[-1]:.2f} s); use a smaller --skip"
        )
    mi = mis[window]
    known = mi[np.isfinite(mi)]
    if len(known) and float(np.ptp(known)) > 1e-9:
        jumps = np.flatnonzero(np.abs(np.diff(mi)) > 1e-9)
        change = float(times[window][jumps[0] + 1] if len(jumps) else times[window][0])
        raise AmosError(
            f"{path}: MI changes inside the window ({known[0]:g} -> {known[-1]:g} at {change:.2f} s); "
            "analyse one gait at a time with --skip and --until"
        )
    contacts = np.array([s.sensors.foot_contact for s in steps])[window]
    analysis = analyse_contacts(contacts, step_s, contact_threshold(config.preprocessing))
    return GaitResult(
        log=str(path),
        mi=float(known[0]) if len(known) else None,
        skip_s=skip_s,
        start_t=float(times[window][0]),
        end_t=float(times[window][-1]),
        analysis=analysis,
    )
