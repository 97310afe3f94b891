"""From noisy per-frame labels to a stable terrain class: an M-of-N vote with hysteresis.

Pure and clock-free: the caller passes the newest label and the current time. Each *new* label (a newer
capture time than the last one counted) votes once, however many control steps it is read on. The class
changes only when ``agreement`` of the last ``window`` votes name the same other class; until a first
class reaches that agreement the result is None. A stale label (older than ``stale_after_s``), a failing
classifier or a low-confidence label never changes the class: the current one is held and the reason
says why. A stale spell also empties the window, so old votes cannot combine with fresh ones across a gap.

A label votes only when its class probability reaches ``min_confidence`` and (when ``max_ood_score`` is
set) its out-of-distribution score stays at or below it; otherwise the class is held and the reason says
why (docs/terrain.md#confidence-and-out-of-distribution).

Every reason starts with one keyword - ``waiting``, ``switched``, ``confirmed``, ``held``, ``stale``,
``failing``, ``low-confidence`` or ``out-of-distribution`` - then a colon and the details, so logs can be
filtered.
"""

from __future__ import annotations

from collections import Counter, deque
from typing import NamedTuple

from amosctl.terrain.config import RuntimeConfig
from amosctl.terrain.worker import TerrainLabel


class TerrainDecision(NamedTuple):
    cls: str | None
    """The stable class (None until one has reached agreement)."""
    reason: str


class TerrainSmoother:
    """M-of-N vote over new labels; see the module docstring."""

    def __init__(self, config: RuntimeConfig, initial: str | None = None) -> None:
        self.config = config
        self.current: str | None = initial
        self._votes: deque[str] = deque(maxlen=config.window)
        self._last_t: float | None = None

    def _holding(self) -> str:
        return f"holding {self.current}" if self.current is not None else "no class yet"

    def update(self, label: TerrainLabel | None, now: float, error: str | None = None) -> TerrainDecision:
        """Fold in the newest ``label`` (may repeat the last one, or be None) at time ``now``.

        ``error`` is the classifier's failure message when its newest attempt failed (see
        :meth:`~amosctl.terrain.worker.TerrainWorker.error`); the class is then held.
        """
        cfg = self.config
        if error is not None:
            return TerrainDecision(self.current, f"failing: {error}; {self._holding()}")
        if label is None:
            return TerrainDecision(self.current, f"waiting: no terrain label yet; {self._holding()}")
        age = now - label.t
        if age > cfg.stale_after_s:
            self._votes.clear()
            return TerrainDecision(
                self.current,
                f"stale: last label is {age:.2f} s old (limit {cfg.stale_after_s:g} s); {self._holding()}",
            )
        if label.t != self._last_t:  # a new capture (a reset clock counts as new too)
            self._last_t = label.t
            if label.confidence < cfg.min_confidence:
                return TerrainDecision(
                    self.current,
                    f"low-confidence: {label.cls} at {label.confidence:.2f} < {cfg.min_confidence:g} "
                    f"does not vote; {self._holding()}",
                )
            ood = label.ood_score
            if cfg.max_ood_score > 0 and ood is not None and ood > cfg.max_ood_score:
                return TerrainDecision(
                    self.current,
                    f"out-of-distribution: {label.cls} with score {ood:.2f} > {cfg.max_ood_score:g} "
                    f"does not vote; {self._holding()}",
                )
            self._votes.append(label.cls)
        if not self._votes:
            return TerrainDecision(self.current, f"waiting: no vote yet; {self._holding()}")
        top, n = Counter(self._votes).most_common(1)[0]
        tally = f"{n}/{len(self._votes)} of window {cfg.window}"
        if top == self.current:
            return TerrainDecision(self.current, f"confirmed: {top} ({tally})")
        if n >= cfg.agreement:
            before = self.current
            self.current = top
            return TerrainDecision(top, f"switched: {before} -> {top} ({tally}, need {cfg.agreement})")
        return TerrainDecision(
            self.current, f"held: {top} has {tally}, needs {cfg.agreement}; {self._holding()}"
        )
