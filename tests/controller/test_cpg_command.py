"""``amosctl cpg``: JSON keys and values against the equations and the delay table; errors."""

from __future__ import annotations

import json
import math

import pytest
from typer.testing import CliRunner

from amosctl.cli import app, main

# docs/original-code.md#delay-line-wiring
CTR_DELAY = {"R1": 34, "R2": 17, "R3": 0, "L1": 82, "L2": 65, "L3": 48}


def equations_period(mi: float, steps: int = 5000) -> float:
    o1 = o2 = 0.1
    w = 0.18 + mi
    crossings, prev = [], o1
    for k in range(steps):
        o1, o2 = math.tanh(1.4 * o1 + w * o2), math.tanh(1.4 * o2 - w * o1)
        if k > 1000 and prev < 0.0 <= o1:
            crossings.append(k - 1 + prev / (prev - o1))
        prev = o1
    return (crossings[-1] - crossings[0]) / (len(crossings) - 1)


def test_json_output_has_the_documented_keys_and_values() -> None:
    result = CliRunner().invoke(app, ["cpg", "--mi", "0.19", "--steps", "400", "--json"])
    assert result.exit_code == 0, result.output
    data = json.loads(result.output)
    assert {"period_steps", "frequency_hz", "swing_steps", "stance_steps", "phase"} <= set(data)
    period = equations_period(0.19)
    assert data["period_steps"] == pytest.approx(period, rel=0.01)
    assert data["frequency_hz"] == pytest.approx(1.0 / (period * 0.0372), rel=0.01)
    assert 1.0 <= data["swing_steps"] < 0.2 * period
    assert data["swing_steps"] + data["stance_steps"] == pytest.approx(period, abs=1.0)
    assert set(data["phase"]) == set(CTR_DELAY)
    for leg, delay in CTR_DELAY.items():
        phase = data["phase"][leg]
        assert 0.0 <= phase < 1.0
        expected = (delay % period) / period  # each leg's swing starts its CTr delay after R3's
        assert min(abs(phase - expected), 1 - abs(phase - expected)) < 1.5 / period, (leg, phase, expected)


def test_human_output_shows_the_same_names_and_a_gait_diagram() -> None:
    result = CliRunner().invoke(app, ["cpg", "--mi", "0.06", "--steps", "500"], env={"COLUMNS": "120"})
    assert result.exit_code == 0, result.output
    for name in ("period_steps", "frequency_hz", "swing_steps", "stance_steps", "R1", "L3", "█", "·"):
        assert name in result.output


def test_impossible_mi_and_too_short_runs_are_clear_errors(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as info:
        main(["cpg", "--mi", "0.9"])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert "controller.cpg.mi" in err and "<= 0.5" in err and "Traceback" not in err
    with pytest.raises(SystemExit) as info:
        main(["cpg", "--mi", "0.02", "--steps", "150"])
    assert info.value.code == 1
    assert "steps" in capsys.readouterr().err


def test_chaotic_mode_runs_through_the_command() -> None:
    result = CliRunner().invoke(app, ["cpg", "--chaotic", "--steps", "600", "--json"])
    assert result.exit_code == 0, result.output
    data = json.loads(result.output)
    assert data["mode"] == "chaotic" and data["mi"] is None and 0.0 < data["period_steps"] < 50.0


def test_the_app_function_gives_what_the_command_prints() -> None:
    from amosctl.app.cpg import open_loop_cpg

    result = open_loop_cpg(0.19, 400)
    printed = json.loads(CliRunner().invoke(app, ["cpg", "--mi", "0.19", "--steps", "400", "--json"]).output)
    assert result.as_dict() == printed
    assert result.report.swing.shape[1] == 6
