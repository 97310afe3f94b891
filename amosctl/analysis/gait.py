"""Gait analysis from measured foot contacts: duty factor, stride period, phases and a gait label per run.

The paper's gait diagrams (Figures 4 and A3) come from the robot's foot-contact sensors; this is the same
measurement on any recorded contacts. Input is one row per controller step and one column per leg (R1, R2,
R3, L1, L2, L3), contact in [0, 1] (1 = on the ground), NaN where the body delivered no reading.

* Stance: the controller's own foot-contact rule (docs/original-code.md#foot-contact-preprocessing): a
  reading below ``air_below`` is "no contact", and a hysteresis neuron o = tanh(w_in u + w_rec o) over the
  binarised input decides (o < 0 is stance). The numbers come from the profile's
  ``controller.preprocessing``, so the analysis and the forward models see the same stance.
* Phase: the swing-onset (lift-off) phase relative to R3, :func:`amosctl.analysis.phase.onset_phases`,
  the definition ``amosctl cpg`` uses for the commanded pattern, so the two compare directly.
* Label: :data:`GAIT_TEMPLATES`, a table of the paper's gaits as leg groups that swing together and the
  phase lags between groups, each with a tolerance; the best-fitting template within tolerance names the
  gait, none within tolerance is ``intermixed``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal, get_args

import numpy as np
from numpy.typing import NDArray

from amosctl.analysis.phase import (
    REFERENCE_LEG,
    circular_mean,
    circular_range,
    onset_phases,
    swing_onsets,
)
from amosctl.errors import AmosError
from amosctl.robot import LEG_NAMES, N_LEGS

GaitLabel = Literal["wave", "tetrapod", "caterpillar", "tripod", "intermixed"]
GAIT_LABELS: tuple[GaitLabel, ...] = get_args(GaitLabel)


class GaitAnalysisError(AmosError):
    """The contacts cannot be analysed (wrong shape, values out of range, no leg completes a stride)."""


@dataclass(frozen=True, slots=True)
class ContactThreshold:
    """The controller's foot-contact binarisation (``controller.preprocessing``), as plain numbers."""

    air_below: float
    """A reading below this is "no contact" (0.05 for the default ``fc_binary_threshold`` 0.9)."""
    input_weight: float
    """Weight of the binarised input in the hysteresis neuron (``fc_input_weight``)."""
    recurrent_weight: float
    """Self weight of the hysteresis neuron (``fc_recurrent_weight``)."""


# --------------------------------------------------------------------------- the gait templates

SPREAD_TOLERANCE = 0.2
"""Legs of a group "swing together" when their lift-offs lie within this arc (cycles)."""
LAG_TOLERANCE = 0.15
"""A group lag within this of the expected lag (cycles) fits."""
OVERLAP_TOLERANCE = 0.1
"""Fraction of the steps on which more legs may swing at once than the template allows."""


@dataclass(frozen=True, slots=True)
class GaitTemplate:
    """One gait as measurable criteria: which legs swing together and how the groups follow each other."""

    label: GaitLabel
    groups: tuple[tuple[str, ...], ...]
    """Legs that swing together (each group's lift-off spread at most ``max_spread``)."""
    lags: tuple[tuple[int, int, float, float], ...]
    """(group a, group b, expected lag of b's lift-off after a's in cycles, tolerance)."""
    max_concurrent: int
    """At most this many legs in swing at once (except on ``OVERLAP_TOLERANCE`` of the steps)."""
    min_duty: float = 0.0
    """Every leg's duty factor at least this."""
    max_spread: float = SPREAD_TOLERANCE
    note: str = ""


_SIDE_WAVE = (0.25, 0.2)  # a metachronal lag, hind -> middle -> front on one side: within (0.05, 0.45)
_THIRD = (1.0 / 3.0, LAG_TOLERANCE)

GAIT_TEMPLATES: tuple[GaitTemplate, ...] = (
    GaitTemplate(
        "wave",
        groups=(("R3",), ("R2",), ("R1",), ("L3",), ("L2",), ("L1",)),
        lags=((0, 1, *_SIDE_WAVE), (1, 2, *_SIDE_WAVE), (3, 4, *_SIDE_WAVE), (4, 5, *_SIDE_WAVE)),
        max_concurrent=1,
        min_duty=0.75,
        note="one leg swings at a time, back to front on each side, duty factor high",
    ),
    GaitTemplate(
        "tetrapod",
        groups=(("R3", "L2"), ("R2", "L1"), ("R1", "L3")),
        lags=((0, 1, *_THIRD), (1, 2, *_THIRD)),
        max_concurrent=2,
        note="three diagonal pairs swing in turn, a third of a cycle apart (left side leading)",
    ),
    GaitTemplate(
        "tetrapod",
        groups=(("L3", "R2"), ("L2", "R1"), ("L1", "R3")),
        lags=((0, 1, *_THIRD), (1, 2, *_THIRD)),
        max_concurrent=2,
        note="the mirror image: right side leading",
    ),
    GaitTemplate(
        "caterpillar",
        groups=(("R3", "L3"), ("R2", "L2"), ("R1", "L1")),
        lags=((0, 1, *_THIRD), (1, 2, *_THIRD)),
        max_concurrent=2,
        note="left and right legs of a segment swing together, segments back to front",
    ),
    GaitTemplate(
        "tripod",
        groups=(("R1", "R3", "L2"), ("R2", "L1", "L3")),
        lags=((0, 1, 0.5, LAG_TOLERANCE),),
        max_concurrent=3,
        note="R1-R3-L2 and R2-L1-L3 swing in antiphase",
    ),
)
"""The paper's gaits (Figure A3: wave, tetrapod, caterpillar, tripod) as data; ``intermixed`` is none."""


# --------------------------------------------------------------------------- results


@dataclass(frozen=True, slots=True)
class LegGait:
    """One leg's measured stepping. None where the leg never (or only once) lifts its foot."""

    duty_factor: float | None
    """Stance fraction of the leg's complete strides (of the whole window when it has none)."""
    strides: int
    """Complete strides (main lift-off to main lift-off, no missing reading and no skipped cycle between)."""
    stride_steps: float | None
    stride_s: float | None
    swing_steps: float | None
    stance_steps: float | None
    phase: float | None
    """Lift-off phase relative to the reference leg, cycles [0, 1)."""
    extra_liftoffs: int
    """Lift-offs besides each cycle's main one: the foot unloading in stance or touching down in swing."""


@dataclass(frozen=True, slots=True)
class TemplateFit:
    """How well one template fits. ``misfit`` is the worst criterion as a multiple of its tolerance."""

    label: GaitLabel
    groups: tuple[tuple[str, ...], ...]
    spreads: tuple[float | None, ...]
    """Each group's lift-off spread (cycles); None when a leg of it has no phase."""
    lag_errors: tuple[float | None, ...]
    """Each lag's distance from its expected value (cycles)."""
    overlap: float
    """Fraction of steps with more than ``max_concurrent`` legs in swing."""
    misfit: float

    @property
    def fits(self) -> bool:
        """Every criterion within its tolerance."""
        return self.misfit <= 1.0

    def as_dict(self) -> dict[str, Any]:
        """JSON form: groups as ``R1-R3-L2`` strings."""
        return {
            "label": self.label,
            "groups": ["-".join(g) for g in self.groups],
            "spreads": list(self.spreads),
            "lag_errors": list(self.lag_errors),
            "overlap": round(self.overlap, 4),
            "misfit": None if math.isinf(self.misfit) else round(self.misfit, 3),
            "fits": self.fits,
        }


@dataclass(frozen=True, slots=True)
class GaitAnalysis:
    """The measured gait of a window of steps."""

    steps: int
    step_s: float
    reference: str
    """The leg phases are relative to (R3, or the first leg that steps when R3 never lifts)."""
    period_steps: float
    """The stride period (median over the legs that step), the unit of every phase."""
    legs: dict[str, LegGait]
    label: GaitLabel
    nearest: GaitLabel
    """The best-fitting template's label, also when it is out of tolerance (then ``label`` is intermixed)."""
    group_spread: float | None
    """The largest within-group lift-off spread of the nearest template (cycles)."""
    fits: tuple[TemplateFit, ...]
    swing: NDArray[np.bool_]
    """(steps, 6) swing flags (False where unknown), for a gait diagram."""

    def as_dict(self) -> dict[str, Any]:
        """JSON form (``swing`` left out)."""
        return {
            "steps": self.steps,
            "step_s": self.step_s,
            "reference": self.reference,
            "period_steps": round(self.period_steps, 3),
            "period_s": round(self.period_steps * self.step_s, 4),
            "label": self.label,
            "nearest": self.nearest,
            "group_spread": self.group_spread,
            "legs": {name: _leg_dict(leg) for name, leg in self.legs.items()},
            "templates": [f.as_dict() for f in self.fits],
        }


def _leg_dict(leg: LegGait) -> dict[str, Any]:
    return {name: getattr(leg, name) for name in LegGait.__slots__}  # type: ignore[attr-defined]


# --------------------------------------------------------------------------- analysis


def stance_from_contacts(
    contacts: NDArray[np.float64], threshold: ContactThreshold
) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
    """(stance, known), both (steps, 6): the controller's hysteresis neuron run over the readings.

    A missing reading (NaN) is unknown and leaves the neuron as it was.
    """
    known = ~np.isnan(contacts)
    stance = np.zeros(contacts.shape, dtype=bool)
    o = np.zeros(contacts.shape[1])
    for k in range(contacts.shape[0]):
        row = contacts[k]
        ok = known[k]
        u = np.where(row < threshold.air_below, -threshold.input_weight, threshold.input_weight)
        o = np.where(ok, np.tanh(threshold.recurrent_weight * o - u), o)
        stance[k] = o < 0.0
    return stance & known, known


def _check_contacts(contacts: NDArray[np.float64]) -> NDArray[np.float64]:
    a = np.asarray(contacts, dtype=np.float64)
    if a.ndim != 2 or a.shape[1] != N_LEGS:
        raise GaitAnalysisError(f"foot contacts must be steps x {N_LEGS} legs, got shape {a.shape}")
    finite = a[~np.isnan(a)]
    if np.any(~np.isfinite(finite)) or np.any((finite < 0.0) | (finite > 1.0)):
        raise GaitAnalysisError("foot contacts must lie in [0, 1] (NaN for a missing reading)")
    missing = [LEG_NAMES[i] for i in range(N_LEGS) if np.all(np.isnan(a[:, i]))]
    if missing:
        raise GaitAnalysisError(f"no foot-contact reading for {', '.join(missing)} in the analysed window")
    return a


def analyse_contacts(
    contacts: NDArray[np.float64], step_s: float, threshold: ContactThreshold
) -> GaitAnalysis:
    """The gait of ``contacts`` (steps x 6, [0, 1], NaN = missing), one row per step of ``step_s`` s."""
    a = _check_contacts(contacts)
    stance, known = stance_from_contacts(a, threshold)
    return analyse_swing(known & ~stance, known, step_s)


def analyse_swing(swing: NDArray[np.bool_], known: NDArray[np.bool_], step_s: float) -> GaitAnalysis:
    """The gait of per-step swing flags (steps x 6), ``known`` False where the state is unknown.

    Also the entry point for a commanded pattern (``amosctl cpg``'s swing flags, all known).
    """
    if not (math.isfinite(step_s) and step_s > 0.0):
        raise GaitAnalysisError(f"the step length must be a positive number of seconds, got {step_s}")
    known = np.asarray(known, dtype=bool)
    swing = drop_single_steps(np.asarray(swing, dtype=bool) & known, known)
    n = swing.shape[0]
    liftoffs = swing_onsets(swing, known)
    pooled = [d for i in range(N_LEGS) for d in _intervals(liftoffs[i], known[:, i])]
    if not pooled:
        raise GaitAnalysisError(
            f"no leg completes a stride (lift-off to lift-off) in the {n} analysed steps; "
            "analyse a longer window, or the robot did not walk"
        )
    rough = float(np.median(pooled))
    main = [_main_liftoffs(liftoffs[i], swing[:, i], rough) for i in range(N_LEGS)]
    strides = [[d for d in _intervals(main[i], known[:, i]) if d < 1.5 * rough] for i in range(N_LEGS)]
    periods = [float(np.mean(s)) for s in strides if s]
    period = float(np.median(periods)) if periods else rough
    order = [LEG_NAMES.index(REFERENCE_LEG), *range(N_LEGS)]
    reference = next(i for i in order if len(main[i]))
    phases = onset_phases(main, period, reference)
    legs = {
        name: _leg(swing[:, i], known[:, i], main[i], strides[i], phases[i], step_s, len(liftoffs[i]))
        for i, name in enumerate(LEG_NAMES)
    }
    concurrent = np.where(known.all(axis=1), swing.sum(axis=1), -1)
    fits = tuple(_fit(t, phases, legs, concurrent) for t in GAIT_TEMPLATES)
    best = min(fits, key=lambda f: f.misfit)
    spreads = [s for s in best.spreads if s is not None]
    return GaitAnalysis(
        steps=n,
        step_s=step_s,
        reference=LEG_NAMES[reference],
        period_steps=period,
        legs=legs,
        label=best.label if best.fits else "intermixed",
        nearest=best.label,
        group_spread=max(spreads) if spreads else None,
        fits=fits,
        swing=swing,
    )


def drop_single_steps(swing: NDArray[np.bool_], known: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """Swing flags with one-step swings and one-step stances between known readings taken as their
    neighbours' state: one step (37 ms on AMOS II) is a sensor blip or a toe scraping in swing, not a step."""
    out = swing.copy()
    for k in range(1, len(out) - 1):
        lone = (out[k] != out[k - 1]) & (out[k] != out[k + 1])
        flip = lone & known[k - 1] & known[k] & known[k + 1]
        out[k] = np.where(flip, out[k - 1], out[k])
    return out


def _intervals(onsets: NDArray[np.intp], known: NDArray[np.bool_]) -> list[int]:
    """Lift-off to lift-off intervals with no missing reading between."""
    return [int(b - a) for a, b in zip(onsets[:-1], onsets[1:], strict=True) if known[a:b].all()]


def _main_liftoffs(liftoffs: NDArray[np.intp], swing: NDArray[np.bool_], period: float) -> NDArray[np.intp]:
    """The lift-off of each cycle's longest swing: a foot that unloads in late stance (lifts, lands, then
    swings) or scrapes and lifts again has several lift-offs a cycle, and its stride starts at one of them.

    Longest swings first, each kept unless a kept one lies within half a ``period``.
    """
    lengths = []
    for start in liftoffs:
        stop = np.flatnonzero(~swing[start:])
        lengths.append(int(stop[0]) if len(stop) else len(swing) - int(start))
    kept: list[int] = []
    for idx in sorted(range(len(liftoffs)), key=lambda i: (-lengths[i], liftoffs[i])):
        if all(abs(int(liftoffs[idx]) - k) >= 0.5 * period for k in kept):
            kept.append(int(liftoffs[idx]))
    return np.array(sorted(kept), dtype=np.intp)


def _runs(flags: NDArray[np.bool_], known: NDArray[np.bool_], value: bool) -> list[int]:
    """Lengths of the complete runs of ``value`` inside stretches of known readings."""
    runs: list[int] = []
    edges = np.flatnonzero(np.diff(np.concatenate([[0], known.astype(np.int8), [0]])))
    for a, b in zip(edges[::2], edges[1::2], strict=True):
        seg = flags[a:b]
        change = np.flatnonzero(seg[1:] != seg[:-1]) + 1
        bounds = np.concatenate([[0], change, [len(seg)]])
        runs.extend(
            int(q - p)
            for p, q in zip(bounds[:-1], bounds[1:], strict=True)
            if p > 0 and q < len(seg) and bool(seg[p]) == value
        )
    return runs


def _mean(values: list[int]) -> float | None:
    return round(float(np.mean(values)), 2) if values else None


def _leg(
    swing: NDArray[np.bool_],
    known: NDArray[np.bool_],
    onsets: NDArray[np.intp],
    strides: list[int],
    phase: float | None,
    step_s: float,
    liftoffs: int,
) -> LegGait:
    span = slice(int(onsets[0]), int(onsets[-1])) if len(onsets) >= 2 else slice(0, len(swing))
    seen = known[span]
    duty = float(np.sum(~swing[span] & seen) / np.sum(seen)) if np.any(seen) else None
    stride = float(np.mean(strides)) if strides else None
    return LegGait(
        duty_factor=None if duty is None else round(duty, 3),
        strides=len(strides),
        stride_steps=None if stride is None else round(stride, 2),
        stride_s=None if stride is None else round(stride * step_s, 4),
        swing_steps=_mean(_runs(swing, known, True)),
        stance_steps=_mean(_runs(swing, known, False)),
        phase=phase,
        extra_liftoffs=liftoffs - len(onsets),
    )


def _wrapped(x: float) -> float:
    """Distance of ``x`` cycles from the nearest whole cycle, in [0, 0.5]."""
    return abs((x + 0.5) % 1.0 - 0.5)


def _fit(
    template: GaitTemplate,
    phases: list[float | None],
    legs: dict[str, LegGait],
    concurrent: NDArray[np.int64],
) -> TemplateFit:
    group_phases: list[float | None] = []
    spreads: list[float | None] = []
    for group in template.groups:
        members = [phases[LEG_NAMES.index(leg)] for leg in group]
        if any(p is None for p in members):
            group_phases.append(None)
            spreads.append(None)
        else:
            values = [p for p in members if p is not None]
            group_phases.append(circular_mean(values))
            spreads.append(round(circular_range(values), 4))
    lag_errors: list[float | None] = []
    ratios: list[float] = []
    for a, b, expected, tolerance in template.lags:
        pa, pb = group_phases[a], group_phases[b]
        if pa is None or pb is None:
            lag_errors.append(None)
            continue
        error = _wrapped(pb - pa - expected)
        lag_errors.append(round(error, 4))
        ratios.append(error / tolerance)
    counted = concurrent[concurrent >= 0]
    overlap = float(np.mean(counted > template.max_concurrent)) if len(counted) else 0.0
    ratios.append(overlap / OVERLAP_TOLERANCE)
    ratios.extend(s / template.max_spread for s in spreads if s is not None)
    duties = [leg.duty_factor for leg in legs.values()]
    if template.min_duty > 0.0:
        low = min(1.0 if d is None else d for d in duties)
        ratios.append((1.0 - low) / (1.0 - template.min_duty))
    incomplete = any(s is None for s in spreads) or any(e is None for e in lag_errors)
    return TemplateFit(
        label=template.label,
        groups=template.groups,
        spreads=tuple(spreads),
        lag_errors=tuple(lag_errors),
        overlap=overlap,
        misfit=math.inf if incomplete else max(ratios),
    )
