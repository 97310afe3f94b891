"""The smoother switches only after the configured agreement and holds on stale or failing input."""

from __future__ import annotations

from collections import deque

from hypothesis import given, settings
from hypothesis import strategies as st

from amosctl.terrain.config import RuntimeConfig
from amosctl.terrain.smoothing import TerrainSmoother
from amosctl.terrain.worker import TerrainLabel


def _label(cls: str, t: float, confidence: float = 1.0) -> TerrainLabel:
    return TerrainLabel(cls, confidence, t, {}, 0.001)


def test_switches_only_after_agreement():
    s = TerrainSmoother(RuntimeConfig(window=5, agreement=3, stale_after_s=1.0), initial="hard")
    seq = ["loose", "hard", "loose", "hard", "loose"]  # loose reaches 3 of 5 on the 5th label
    got = [s.update(_label(c, 0.2 * k), 0.2 * k) for k, c in enumerate(seq)]
    assert [d.cls for d in got] == ["hard"] * 4 + ["loose"]
    assert got[-1].reason.startswith("switched: hard -> loose")
    assert got[2].reason.startswith("held:")


def test_repeated_reads_of_one_label_vote_once():
    s = TerrainSmoother(RuntimeConfig(window=5, agreement=3, stale_after_s=1.0), initial="hard")
    label = _label("rough", 0.0)
    for step in range(20):  # the 27 Hz loop reads the same label many times
        decision = s.update(label, step / 27)
    assert decision.cls == "hard"


def test_stale_label_holds_the_class_and_says_why():
    s = TerrainSmoother(RuntimeConfig(window=3, agreement=2, stale_after_s=0.5), initial=None)
    s.update(_label("loose", 0.0), 0.0)
    d = s.update(_label("loose", 0.1), 0.1)
    assert d.cls == "loose"
    d = s.update(_label("rough", 0.2), 2.0)  # arrives 1.8 s after capture
    assert d.cls == "loose"
    assert d.reason.startswith("stale:") and "1.80 s" in d.reason
    # the stale spell emptied the window: one fresh rough vote is not enough
    d = s.update(_label("rough", 2.1), 2.1)
    assert d.cls == "loose"
    d = s.update(_label("rough", 2.2), 2.2)
    assert d.cls == "rough"


def test_failing_classifier_holds_the_class():
    s = TerrainSmoother(RuntimeConfig(window=1, agreement=1), initial="hard")
    d = s.update(_label("loose", 1.0), 1.0, error="ValueError: bad frame")
    assert d.cls == "hard"
    assert d.reason.startswith("failing: ValueError: bad frame")


def test_low_confidence_labels_do_not_vote():
    s = TerrainSmoother(RuntimeConfig(window=2, agreement=2, min_confidence=0.5), initial="hard")
    s.update(_label("loose", 0.0, 0.9), 0.0)
    d = s.update(_label("loose", 0.1, 0.2), 0.1)
    assert d.cls == "hard" and d.reason.startswith("low-confidence:")
    d = s.update(_label("loose", 0.2, 0.9), 0.2)
    assert d.cls == "loose"


def test_no_label_waits():
    d = TerrainSmoother(RuntimeConfig()).update(None, 0.0)
    assert d.cls is None and d.reason.startswith("waiting:")


@settings(max_examples=200, deadline=None)
@given(
    labels=st.lists(st.sampled_from(["hard", "loose", "rough", "vegetated"]), min_size=1, max_size=40),
    window=st.integers(1, 7),
    data=st.data(),
)
def test_every_switch_is_backed_by_agreement(labels, window, data):
    """Independent check: after each new label, a change of class needs >= agreement of the last
    ``window`` labels to name the new class."""
    agreement = data.draw(st.integers(1, window))
    s = TerrainSmoother(RuntimeConfig(window=window, agreement=agreement, stale_after_s=10.0))
    recent: deque[str] = deque(maxlen=window)
    current = None
    for k, c in enumerate(labels):
        recent.append(c)
        d = s.update(_label(c, float(k)), float(k))
        if d.cls != current:
            assert recent.count(d.cls) >= agreement
        else:
            assert d.cls is None or not d.reason.startswith("switched")
        current = d.cls
