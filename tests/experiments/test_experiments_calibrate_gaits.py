"""``amosctl calibrate-gaits``: a tiny energy sweep writes a profile that loads, extends the one it
started from and whose ``[terrain_gaits]`` the behaviour selector uses; on the real robot the command
prompts between cells (a fake input here)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import pytest

from amosctl.app.calibrate_gaits import CalibrateGaitsRequest, calibrate_gaits, parse_mi_range
from amosctl.commands.calibrate_gaits import robot_prompts
from amosctl.profile import load_profile
from amosctl.runtime.behaviour import BehaviourSelector


def _selected_mi(profile_path: Path, terrain: str) -> float:
    selector = BehaviourSelector(load_profile(profile_path).profile, gait="auto")
    selector.update(0.0, None, terrain=terrain)
    drive, _ = selector.update(0.04, None, terrain=terrain)
    return drive.mi


@pytest.mark.slow
def test_a_tiny_sweep_writes_a_profile_the_gait_selector_uses(tmp_path: Path) -> None:
    out = tmp_path / "my-gaits.toml"
    request = CalibrateGaitsRequest(out=out, grounds=("flat", "loose"), mis=(0.06, 0.19), seeds=1,
                                    duration_s=4.0, workers=1, cache=tmp_path / "cache")  # fmt: skip
    result = calibrate_gaits(request)
    assert set(result.table) == {"hard", "loose"}
    text = out.read_text()
    assert text.startswith("# written by amosctl calibrate-gaits") and 'extends = "flat"' in text
    loaded = load_profile(out)
    assert loaded.chain[-1].name == "flat.toml" or any(p.name == "flat.toml" for p in loaded.chain)
    for terrain, mi in result.chosen_mi.items():
        assert mi is not None
        assert loaded.profile.gaits[loaded.profile.terrain_gaits[terrain]] == pytest.approx(mi)
        assert _selected_mi(out, terrain) == pytest.approx(mi)


def _fake_walk(params: Mapping[str, Any], seed: int) -> Mapping[str, Any]:
    return {"forward_m": None, "energy_j": 100.0 + 1000.0 * abs(float(params["mi"]) - 0.06), "fell": False}


def test_on_the_robot_it_prompts_before_each_cell_and_asks_the_distance(tmp_path: Path) -> None:
    asked: list[str] = []
    answers = iter(["", "1.0", "", "2.0"])

    def ask(prompt: str) -> str:
        asked.append(prompt)
        return next(answers)

    reposition, distance = robot_prompts(ask)
    out = tmp_path / "robot.toml"
    request = CalibrateGaitsRequest(out=out, grounds=("rough",), mis=(0.06, 0.19), seeds=1, driver="mboard")
    result = calibrate_gaits(request, reposition=reposition, distance=distance, walk=_fake_walk)
    assert len(asked) == 4 and "Put the robot at the start on rough" in asked[0]
    assert result.chosen_mi == {"rough": 0.06} and result.table == {"rough": "tetrapod"}
    assert _selected_mi(out, "rough") == pytest.approx(0.06)


def test_q_at_the_prompt_stops_and_writes_nothing(tmp_path: Path) -> None:
    reposition, distance = robot_prompts(lambda prompt: "q")
    out = tmp_path / "robot.toml"
    request = CalibrateGaitsRequest(out=out, grounds=("rough",), mis=(0.06,), seeds=1, driver="mboard")
    result = calibrate_gaits(request, reposition=reposition, distance=distance, walk=_fake_walk)
    assert result.stopped and not out.exists()


def test_mi_ranges() -> None:
    assert parse_mi_range("0.02:0.05:0.01") == (0.02, 0.03, 0.04, 0.05)
    assert parse_mi_range("0.04,0.19") == (0.04, 0.19)
