"""Module VI: searching and elevation control per leg (accumulators S and E), vectorised over the legs.

S (searching) sums the positive reflex error (lost contact while stance is expected) and resets to 0
whenever the leg's CTr signal says swing; above ``searching_threshold`` it lowers the CTr joint and extends
the FTi joint by a gain per unit S, so the leg reaches down for a foothold. E (elevation) sums |e| of
negative errors (contact while swing is expected) and resets on any positive error; above
``elevation_threshold`` the leg is lifted (CTr, FTi to fixed angles) and its TC joint is held. Either can
be switched off at run time; with ``require_trained_model`` only legs with a trained forward model react.
Onsets (a reflex becoming active this step) are kept for the snapshot and the controller's events.
"""

from __future__ import annotations

import numpy as np

from amosctl.robot import LEG_POSITION, N_LEGS
from amosctl.runtime.controller.config import LocalLegConfig

_POS = {"front": 0, "middle": 1, "hind": 2}


class LocalLegControl:
    """S and E for six legs plus the resulting joint shifts and elevation mask."""

    __slots__ = (
        "_c",
        "searching_enabled",
        "elevation_enabled",
        "tc_inhibition",
        "ir_elevation",
        "S",
        "E",
        "searching",
        "elevating",
        "searching_onset",
        "elevation_onset",
        "ctr_shift_deg",
        "fti_shift_deg",
        "_ctr_gain",
        "_fti_gain",
        "_zero",
    )

    def __init__(self, config: LocalLegConfig) -> None:
        self._c = config
        self.searching_enabled = config.searching
        self.elevation_enabled = config.elevation
        self.tc_inhibition = config.tc_inhibition
        self.ir_elevation = config.ir_elevation
        pos = [_POS[LEG_POSITION[leg]] for leg in range(N_LEGS)]
        self._ctr_gain = np.array([config.searching_ctr_deg_per_unit[p] for p in pos])
        self._fti_gain = np.array([config.searching_fti_deg_per_unit[p] for p in pos])
        self.S = np.zeros(N_LEGS)
        self.E = np.zeros(N_LEGS)
        self.searching = np.zeros(N_LEGS, dtype=bool)
        self.elevating = np.zeros(N_LEGS, dtype=bool)
        self.searching_onset = np.zeros(N_LEGS, dtype=bool)
        self.elevation_onset = np.zeros(N_LEGS, dtype=bool)
        self.ctr_shift_deg = np.zeros(N_LEGS)
        self.fti_shift_deg = np.zeros(N_LEGS)
        self._zero = np.zeros(N_LEGS)

    def reset(self) -> None:
        """Clear accumulators and flags (switches keep their current setting)."""
        for a in (self.S, self.E, self.ctr_shift_deg, self.fti_shift_deg):
            a[:] = 0.0
        for b in (self.searching, self.elevating, self.searching_onset, self.elevation_onset):
            b[:] = False

    def step(
        self, error: np.ndarray, ctr: np.ndarray, gate: np.ndarray | None, ir: np.ndarray | None
    ) -> None:
        """Update S, E, the active masks, onsets and shifts.

        ``error``: (6,) reflex error e = T - P; ``ctr``: (6,) CTr signals; ``gate``: (6,) bool legs allowed
        to react (trained models), None = all; ``ir``: (6,) bool IR detections, None = none.
        """
        c = self._c
        cap = c.accumulator_max
        swing = ctr > c.swing_ctr_threshold
        s = self.S
        s += np.maximum(error, 0.0)
        s[swing] = 0.0
        np.minimum(s, cap, out=s)
        e = self.E
        e -= np.minimum(error, 0.0)
        e[error > 0.0] = 0.0
        np.minimum(e, cap, out=e)

        if self.searching_enabled:
            active = s > c.searching_threshold
            if gate is not None:
                active &= gate
        else:
            active = self._zero > 0.0
        np.greater(active, self.searching, out=self.searching_onset)
        self.searching[:] = active
        if self.elevation_enabled:
            elev = e > c.elevation_threshold
            if self.ir_elevation and ir is not None:
                elev |= ir & swing
            if gate is not None:
                elev &= gate
        else:
            elev = self._zero > 0.0
        np.greater(elev, self.elevating, out=self.elevation_onset)
        self.elevating[:] = elev
        np.multiply(s, self._ctr_gain, out=self.ctr_shift_deg)
        self.ctr_shift_deg *= active
        np.multiply(s, self._fti_gain, out=self.fti_shift_deg)
        self.fti_shift_deg *= active
