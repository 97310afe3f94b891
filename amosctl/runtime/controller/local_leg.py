"""Module VI: searching and elevation control per leg (accumulators S and E), vectorised over the legs.

The PD/ND neurons pass the part of the reflex error beyond a noise threshold (positive: lost contact while
stance is expected; negative: contact while swing is expected). S (searching) sums PD and resets to 0 whenever
the leg's CTr signal says swing; above ``searching_threshold`` it lowers the CTr joint and extends the FTi
joint by a gain per unit S, so the leg reaches down for a foothold. E (elevation) sums ND over a run of
consecutive steps and resets when ND falls silent; above ``elevation_threshold`` the leg is lifted (CTr, FTi
to fixed angles) and its TC joint is held (the controller applies these). Either reflex can be switched off at
run time (S and E are still computed and logged); with ``require_trained_model`` only legs with a trained
forward model react. Onsets (a reflex becoming active this step) are kept for the snapshot and the
controller's events.

S and E live in one (2, 6) array so that each update is one numpy operation for both.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from amosctl.robot import LEG_POSITION_INDEX, N_LEGS
from amosctl.runtime.controller.config import LocalLegConfig

SEARCH, ELEVATE = 0, 1
"""Rows of the accumulator and flag arrays."""


class LocalLegControl:
    """S and E for six legs plus the resulting joint shifts and the elevation mask."""

    __slots__ = (
        "_c",
        "_switch",
        "tc_inhibition",
        "ir_elevation",
        "acc",
        "S",
        "E",
        "flags",
        "onsets",
        "searching",
        "elevating",
        "searching_onset",
        "elevation_onset",
        "ctr_shift_deg",
        "fti_shift_deg",
        "_ctr_gain",
        "_fti_gain",
        "_zero",
        "_one",
        "_zero6",
        "_thresholds",
        "_error_threshold",
        "_swing",
        "_d",
        "_keep",
        "_views",
        "_swing_ir",
        "_new_e",
        "_new",
        "_allowed",
        "_gate",
        "_n_active",
        "n_searching",
        "n_elevating",
    )

    def __init__(self, config: LocalLegConfig) -> None:
        self._c = config
        self._switch = np.array([config.searching, config.elevation])
        self.tc_inhibition = config.tc_inhibition
        self.ir_elevation = config.ir_elevation
        self._ctr_gain = np.array([config.searching_ctr_deg_per_unit[p] for p in LEG_POSITION_INDEX])
        self._fti_gain = np.array([config.searching_fti_deg_per_unit[p] for p in LEG_POSITION_INDEX])
        self.acc = np.zeros((2, N_LEGS))
        self.S = self.acc[SEARCH]
        self.E = self.acc[ELEVATE]
        self.flags = np.zeros((2, N_LEGS), dtype=bool)
        self.onsets = np.zeros((2, N_LEGS), dtype=bool)
        self.searching = self.flags[SEARCH]
        self.elevating = self.flags[ELEVATE]
        self.searching_onset = self.onsets[SEARCH]
        self.elevation_onset = self.onsets[ELEVATE]
        self.ctr_shift_deg = np.zeros(N_LEGS)
        self.fti_shift_deg = np.zeros(N_LEGS)
        self._zero = np.zeros((2, N_LEGS))
        self._one = np.ones(N_LEGS)
        self._zero6 = np.zeros(N_LEGS)
        self._thresholds = np.array(
            [[config.searching_threshold] * N_LEGS, [config.elevation_threshold] * N_LEGS]
        )
        self._swing = np.full(N_LEGS, config.swing_ctr_threshold)
        self._error_threshold = np.full((2, N_LEGS), config.error_threshold)
        self._d = np.zeros((2, N_LEGS))
        self._keep = np.zeros((2, N_LEGS))
        self._new = np.zeros((2, N_LEGS), dtype=bool)
        self._new_e = self._new[ELEVATE]
        self._views = (self._d[SEARCH], self._d[ELEVATE], self._keep[SEARCH], self._keep[ELEVATE])
        self._swing_ir = np.zeros(N_LEGS, dtype=bool)
        self._allowed = np.ones((2, N_LEGS), dtype=bool)
        self._gate: NDArray[np.bool_] | None = None
        self._n_active = 0
        self.n_searching = 0
        self.n_elevating = 0
        self._update_allowed()

    @property
    def searching_enabled(self) -> bool:
        """Whether searching shifts the joints."""
        return bool(self._switch[SEARCH])

    @searching_enabled.setter
    def searching_enabled(self, value: bool) -> None:
        self._switch[SEARCH] = value
        self._update_allowed()

    @property
    def elevation_enabled(self) -> bool:
        """Whether elevation lifts the leg."""
        return bool(self._switch[ELEVATE])

    @elevation_enabled.setter
    def elevation_enabled(self, value: bool) -> None:
        self._switch[ELEVATE] = value
        self._update_allowed()

    def _update_allowed(self) -> None:
        gate = np.ones(N_LEGS, dtype=bool) if self._gate is None else self._gate
        self._allowed[:] = self._switch[:, None] & gate[None, :]

    def set_gate(self, gate: NDArray[np.bool_] | None) -> None:
        """Legs allowed to react ((6,) bool, e.g. trained forward models); None = all."""
        self._gate = None if gate is None else np.array(gate, dtype=bool)
        self._update_allowed()

    def reset(self) -> None:
        """Clear accumulators and flags (switches keep their current setting)."""
        self.acc[:] = 0.0
        self.flags[:] = False
        self.onsets[:] = False
        self.ctr_shift_deg[:] = 0.0
        self.fti_shift_deg[:] = 0.0
        self._n_active = 0
        self.n_searching = 0
        self.n_elevating = 0

    def step(
        self, error: NDArray[np.float64], ctr: NDArray[np.float64], ir: NDArray[np.bool_] | None
    ) -> None:
        """Update S, E, the active flags, onsets and shifts.

        ``error``: (6,) reflex error e = T - P; ``ctr``: (6,) CTr signals; ``ir``: (6,) bool IR detections
        (used when IR elevation is on), None = none.
        """
        d_s, d_e, keep_s, keep_e = self._views
        # PD / ND neurons: the part of +e / -e beyond the noise threshold
        np.copyto(d_s, error)
        np.negative(error, d_e)
        d = self._d
        np.subtract(d, self._error_threshold, d)
        np.heaviside(d_e, self._zero6, keep_e)  # E kept while ND is active
        np.subtract(self._swing, ctr, keep_s)
        np.heaviside(keep_s, self._one, keep_s)  # S kept in stance (C <= threshold)
        np.maximum(d, self._zero, out=d)
        acc = self.acc
        np.add(acc, d, acc)
        np.multiply(acc, self._keep, acc)

        flags = self._new
        np.greater(acc, self._thresholds, flags)
        if self.ir_elevation and ir is not None:
            # IR detection during swing also elevates
            swing_ir = self._swing_ir
            np.greater(ctr, self._swing, swing_ir)
            np.logical_and(swing_ir, ir, swing_ir)
            np.logical_or(self._new_e, swing_ir, self._new_e)
        np.logical_and(flags, self._allowed, flags)
        n = int(np.count_nonzero(flags))
        if n or self._n_active:
            np.greater(flags, self.flags, self.onsets)
            np.copyto(self.flags, flags)
            self._n_active = n
            self.n_searching = int(np.count_nonzero(self.searching))
            self.n_elevating = n - self.n_searching
            if self.n_searching:
                np.multiply(self.S, self._ctr_gain, self.ctr_shift_deg)
                self.ctr_shift_deg *= self.searching
                np.multiply(self.S, self._fti_gain, self.fti_shift_deg)
                self.fti_shift_deg *= self.searching
