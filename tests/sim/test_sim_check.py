"""`amosctl sim-check`: JSON keys, plausible numbers, clean errors."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest
from cli_helpers import run_amosctl

KEYS = [
    "world", "seconds", "distance_m", "mean_speed_m_s", "energy_j", "energy_per_m_j", "roll_deg",
    "pitch_deg", "fell", "real_time_factor",
]  # fmt: skip


def _run(*args: str) -> subprocess.CompletedProcess[str]:
    return run_amosctl("sim-check", *args, timeout=120)


@pytest.mark.slow
def test_sim_check_json_has_exactly_the_documented_keys() -> None:
    done = _run("--seconds", "2", "--json")
    assert done.returncode == 0, done.stderr
    result = json.loads(done.stdout)
    assert list(result) == KEYS
    assert result["world"] == "flat" and result["fell"] is False
    assert result["seconds"] == 2.0 or abs(result["seconds"] - 2.0) < 0.04
    assert result["distance_m"] > 0.15
    assert abs(result["mean_speed_m_s"] - result["distance_m"] / result["seconds"]) < 1e-4  # 4 decimals
    epm = result["energy_j"] / result["distance_m"]  # of rounded figures: a relative tolerance
    assert abs(result["energy_per_m_j"] - epm) < 1e-3 * epm
    assert result["energy_j"] > 0 and result["real_time_factor"] > 0


@pytest.mark.slow
def test_sim_check_table_for_humans() -> None:
    done = _run("--seconds", "1", "--world", "rough")
    assert done.returncode == 0, done.stderr
    for key in KEYS:
        assert key in done.stdout


def test_sim_check_with_a_malformed_world_fails_cleanly(tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text('[[patches]]\nterrain = "lava"\nx = [0, 1]\n', encoding="utf-8")
    done = _run("--world", str(bad), "--json")
    assert done.returncode == 2
    assert "patches.0.terrain" in done.stderr and "bad.toml" in done.stderr
    assert "Traceback" not in done.stderr


def test_the_app_function_reports_progress_and_returns_the_same_keys() -> None:
    from amosctl.app.sim_check import sim_check

    seen: list[tuple[str, int, int]] = []
    result = sim_check("flat", 1.0, on_progress=lambda stage, done, total: seen.append((stage, done, total)))
    assert list(result.as_dict()) == KEYS
    assert seen[0] == ("walking on flat", 0, seen[0][2]) and seen[0][2] > 0
    assert all(done <= total for _, done, total in seen)
