"""Names of the controller's flat, loggable snapshot (fixed for a controller's life).

Scalars first, then per-leg groups named ``GROUP.LEG`` (e.g. ``S.R1``, ``prediction.L3``), legs in the
order of :data:`amosctl.robot.LEG_NAMES`. Flags are 0.0/1.0. Onset flags (``searching_onset.*``,
``elevation_onset.*``, ``fm.converged_onset.*``) are 1.0 only on the step a reflex became active or a
model converged, so a log (or :meth:`Controller.events`) shows every onset.
"""

from __future__ import annotations

from amosctl.robot import LEG_NAMES

SCALARS: tuple[str, ...] = (
    "step",
    "mi",
    "cpg.C1",
    "cpg.C2",
    "pcpg.1",
    "pcpg.2",
    "psn.10",
    "psn.11",
    "vrn.left",
    "vrn.right",
    "input.I1",
    "input.I2",
    "input.I3",
    "input.I4",
    "premotor.TR",
    "premotor.TL",
    "premotor.CR",
    "premotor.FR_outer",
    "premotor.FR_middle",
    "mrc.turn_left",
    "mrc.turn_right",
    "mrc.light_left",
    "mrc.light_right",
    "power.N1",
    "power.gate",
    "bj.n0",
    "bj.n1",
    "bj.n4",
    "bj.output",
    "sensors.invalid",
    "sensors.missing",
    "sensors.invalid_total",
)
"""Scalar entries: step count, MI, CPG/PCPG/PSN/VRN outputs, effective inputs I1..I4 (after the MRC and
N1), the five premotor neurons, the turning MRC and light neurons, N1 and its gate, the backbone neurons,
and the counts of invalid sensor values (this step: out of range or non-finite; missing: non-finite; total
since reset)."""

PER_LEG: tuple[str, ...] = (
    "ctr",
    "fc",
    "ir",
    "F",
    "prediction",
    "error",
    "lp_error",
    "S",
    "E",
    "searching",
    "elevation",
    "searching_onset",
    "elevation_onset",
    "fm.w_rec",
    "fm.w_in",
    "fm.bias",
    "fm.converged",
    "fm.converged_onset",
    "fm.learning",
)
"""Per-leg groups: CTr signal C (efference copy), preprocessed foot contact T, IR detection, forward-model
output F and prediction P, reflex error e = T - P and its low-pass, accumulators S and E, reflex flags and
onsets, forward-model weights, convergence, learning."""


def snapshot_names() -> tuple[str, ...]:
    """All snapshot names in order."""
    return SCALARS + tuple(f"{group}.{leg}" for group in PER_LEG for leg in LEG_NAMES)
