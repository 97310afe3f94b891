"""Swing-onset phases: the one definition of a leg's phase, for commanded and for measured swing.

A leg's phase is the delay from a swing onset of the reference leg (R3, hind right, the leg the delay lines
leave undelayed) to the leg's next swing onset, in cycles [0, 1), averaged on the circle over every
reference onset. ``amosctl cpg`` applies it to the commanded swing (CTr above the swing threshold), the
gait analysis to the measured one (foot off the ground).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

REFERENCE_LEG = "R3"
"""Phases are relative to the swing onset of the hind right leg (undelayed in the delay lines)."""


def zero_crossing_period(signal: NDArray[np.float64]) -> float | None:
    """Mean interval between upward zero crossings (linear interpolation), None if fewer than two."""
    s = signal
    idx = np.flatnonzero((s[:-1] < 0.0) & (s[1:] >= 0.0))
    if len(idx) < 2:
        return None
    t = idx + (-s[idx]) / (s[idx + 1] - s[idx])
    return float(np.mean(np.diff(t)))


def complete_runs(flags: NDArray[np.bool_], value: bool) -> list[int]:
    """Lengths of the complete runs of ``value`` (runs touching either end are dropped: their length is
    unknown)."""
    change = np.flatnonzero(flags[1:] != flags[:-1]) + 1
    bounds = np.concatenate([[0], change, [len(flags)]])
    runs = []
    for a, b in zip(bounds[:-1], bounds[1:], strict=True):
        if a > 0 and b < len(flags) and bool(flags[a]) == value:
            runs.append(int(b - a))
    return runs


def swing_onsets(swing: NDArray[np.bool_], known: NDArray[np.bool_] | None = None) -> list[NDArray[np.intp]]:
    """Per leg (column), the steps where a swing starts: stance at step k-1, swing at step k.

    With ``known`` (same shape), a transition counts only when both samples are known, so a gap in the
    data never makes up an onset.
    """
    start = swing[1:] & ~swing[:-1]
    if known is not None:
        start &= known[1:] & known[:-1]
    return [np.flatnonzero(start[:, leg]) + 1 for leg in range(swing.shape[1])]


def circular_mean(phases: Sequence[float]) -> float:
    """Mean of phases in cycles on the circle, in [0, 1)."""
    angles = [2.0 * math.pi * p for p in phases]
    mean = math.atan2(sum(math.sin(a) for a in angles), sum(math.cos(a) for a in angles))
    return (mean / (2.0 * math.pi)) % 1.0


def circular_range(phases: Sequence[float]) -> float:
    """The shortest arc (cycles, [0, 1)) that holds every phase: 0 when all are equal.

    This is a group's *phase spread*: legs that swing together have a small one.
    """
    if len(phases) < 2:
        return 0.0
    p = sorted(x % 1.0 for x in phases)
    gaps = [b - a for a, b in zip(p, p[1:], strict=False)] + [p[0] + 1.0 - p[-1]]
    return 1.0 - max(gaps)


def onset_phases(onsets: Sequence[NDArray[np.intp]], period: float, reference: int) -> list[float | None]:
    """Each leg's swing-onset phase relative to leg ``reference`` (cycles [0, 1), 4 decimals).

    For every onset of the reference leg the leg's next onset is taken (its previous one when the next lies
    beyond the window); the delays are averaged on the circle. None for a leg that never starts a swing, and
    for every leg when the reference never does.
    """
    ref = onsets[reference]
    if len(ref) == 0:
        return [None] * len(onsets)
    phases: list[float | None] = []
    for leg_onsets in onsets:
        delays = []
        for r in ref:
            later = leg_onsets[leg_onsets >= r]
            if len(later):
                delays.append((later[0] - r) / period)
        if not delays:
            # this leg's next onset lies beyond the window: measure backwards instead
            delays = [-(r - leg_onsets[leg_onsets < r][-1]) / period for r in ref if np.any(leg_onsets < r)]
        phases.append(round(circular_mean(delays), 4) % 1.0 if delays else None)
    return phases
