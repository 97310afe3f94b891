"""Walking after leg damage (paper section 3, Figure 12, Figure A5): with a limp leg the remaining legs and
local leg control keep the robot walking forward. Run through ``amosctl run``'s own entry point
(``amosctl.app.run(RunRequest)``), so profile, calibration, damage schedule and summary are the product's."""

from __future__ import annotations

from pathlib import Path

import pytest

from amosctl.app import RunRequest, run

pytestmark = pytest.mark.slow

SECONDS = 25.0
MI = 0.06


def _run(tmp_path: Path, damage: list[str], name: str):
    done = run(
        RunRequest(
            profile="flat", mi=MI, duration_s=SECONDS, damage=damage, log=str(tmp_path / f"{name}.mcap")
        )
    )
    summary, result = done.summary, done.outcome
    assert result.error is None and not result.fell
    return summary, result


@pytest.fixture(scope="module")
def intact(tmp_path_factory: pytest.TempPathFactory):
    return _run(tmp_path_factory.mktemp("intact"), [], "intact")


def test_walks_on_with_the_whole_right_middle_leg_limp(tmp_path: Path, intact) -> None:
    _, whole = intact
    _, damaged = _run(tmp_path, ["R2.TC=limp", "R2.CTr=limp", "R2.FTi=limp"], "r2")
    assert whole.forward_m > 0.5
    # still walks forward, at more than half the intact distance, and the damage does cost distance
    assert 0.5 * whole.forward_m < damaged.forward_m < 0.97 * whole.forward_m


def test_a_limp_fti_makes_that_leg_search_for_a_foothold(tmp_path: Path, intact) -> None:
    """Paper Figure 12: the FTi joint of L2 disconnected, the tibia hangs, the leg searches, it walks on."""
    base, whole = intact
    summary, damaged = _run(tmp_path, ["L2.FTi=limp@5"], "l2")
    assert base.searching_events["L2"] == 0
    assert summary.searching_events["L2"] >= 3
    # the other legs are unaffected
    assert all(summary.searching_events[leg] == 0 for leg in ("R1", "R3", "L1", "L3"))
    assert damaged.forward_m > 0.6 * whole.forward_m
