"""Gait analysis from foot contacts (amosctl/analysis/gait.py, app/gait.py, ``amosctl gait``).

Unit tests on synthetic contact patterns, property tests on random arrays, and behaviour tests on the
simulator against the paper's gait labels (Figures 4 and A3: MI 0.02/0.04 wave, 0.06 tetrapod, 0.09
caterpillar, 0.12 intermixed, 0.15-0.19 tripod).
"""

from __future__ import annotations

import ast
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from amosctl.analysis.gait import (
    GAIT_LABELS,
    GAIT_TEMPLATES,
    ContactThreshold,
    GaitAnalysis,
    GaitAnalysisError,
    analyse_contacts,
    analyse_swing,
)
from amosctl.errors import AmosError
from amosctl.robot import DEFAULT_STEP_S, LEG_NAMES

THRESHOLD = ContactThreshold(air_below=0.05, input_weight=5.0, recurrent_weight=2.0)
"""The default ``controller.preprocessing`` (fc_binary_threshold 0.9, weights 5 and 2)."""

TRIPOD = {"R1": 0.0, "R3": 0.0, "L2": 0.0, "R2": 0.5, "L1": 0.5, "L3": 0.5}
TETRAPOD = {"R3": 0.0, "L2": 0.0, "R2": 1 / 3, "L1": 1 / 3, "R1": 2 / 3, "L3": 2 / 3}
CATERPILLAR = {"R3": 0.0, "L3": 0.0, "R2": 1 / 3, "L2": 1 / 3, "R1": 2 / 3, "L1": 2 / 3}
WAVE = {"R3": 0.0, "R2": 1 / 6, "R1": 2 / 6, "L3": 3 / 6, "L2": 4 / 6, "L1": 5 / 6}


def pattern(phases: dict[str, float], period: int, swing: int, cycles: int = 8) -> np.ndarray:
    """Contacts (1 stance, 0 swing) of an ideal gait: each leg lifts at its phase for ``swing`` steps."""
    n = period * cycles
    contacts = np.ones((n, 6))
    for leg, phase in phases.items():
        start = int(round(phase * period))
        for k in range(n):
            if (k - start) % period < swing:
                contacts[k, LEG_NAMES.index(leg)] = 0.0
    return contacts


def analyse(contacts: np.ndarray) -> GaitAnalysis:
    return analyse_contacts(contacts, DEFAULT_STEP_S, THRESHOLD)


# --------------------------------------------------------------------------- synthetic patterns


@pytest.mark.parametrize(
    ("phases", "period", "swing", "label"),
    [
        (TRIPOD, 30, 8, "tripod"),
        (TETRAPOD, 60, 12, "tetrapod"),
        (CATERPILLAR, 48, 8, "caterpillar"),
        (WAVE, 96, 12, "wave"),
    ],
)
def test_an_ideal_gait_gets_its_label(phases: dict[str, float], period: int, swing: int, label: str) -> None:
    result = analyse(pattern(phases, period, swing))
    assert result.label == label
    assert result.period_steps == pytest.approx(period)
    assert result.group_spread == pytest.approx(0.0, abs=0.02)
    for leg in result.legs.values():
        assert leg.duty_factor == pytest.approx(1 - swing / period, abs=0.01)
        assert leg.stride_steps == pytest.approx(period)
        assert leg.stride_s == pytest.approx(period * DEFAULT_STEP_S, rel=1e-3)
    assert result.legs["R3"].phase == 0.0
    for name, phase in phases.items():
        assert result.legs[name].phase == pytest.approx(round(phase * period) / period, abs=1e-3)


def test_a_loose_tripod_is_intermixed_but_nearest_tripod() -> None:
    """A group spread beyond the tolerance (here 0.225 cycles) leaves the tripod template."""
    loose = dict(TRIPOD, L2=0.225, L3=0.725)
    result = analyse(pattern(loose, 40, 8))
    assert result.label == "intermixed"
    assert result.nearest == "tripod"
    assert result.group_spread == pytest.approx(0.225, abs=0.01)


def test_a_leg_that_never_lifts_has_duty_one_and_no_phase() -> None:
    contacts = pattern(TRIPOD, 30, 8)
    contacts[:, LEG_NAMES.index("L2")] = 1.0
    result = analyse(contacts)
    leg = result.legs["L2"]
    assert (leg.duty_factor, leg.phase, leg.stride_steps, leg.strides) == (1.0, None, None, 0)
    assert result.label == "intermixed"  # a tripod needs L2
    assert result.legs["R1"].phase == 0.0


def test_the_reference_leg_never_lifting_uses_the_next_leg() -> None:
    contacts = pattern(TRIPOD, 30, 8)
    contacts[:, LEG_NAMES.index("R3")] = 1.0
    result = analyse(contacts)
    assert result.reference == "R1"
    assert result.legs["R2"].phase == pytest.approx(0.5, abs=0.02)


def test_missing_readings_are_skipped_not_made_up() -> None:
    contacts = pattern(TRIPOD, 30, 8, cycles=12)
    rng = np.random.default_rng(1)
    contacts[rng.random(contacts.shape) < 0.05] = np.nan
    result = analyse(contacts)
    assert result.label == "tripod"
    assert result.period_steps == pytest.approx(30, abs=0.5)
    assert all(leg.duty_factor == pytest.approx(22 / 30, abs=0.03) for leg in result.legs.values())


def test_single_step_blips_are_not_strides() -> None:
    """A one-step touch in swing (a toe scraping) or lift in stance (sensor noise) is not a step."""
    contacts = pattern(TRIPOD, 30, 8)
    contacts[33, LEG_NAMES.index("R1")] = 1.0  # mid-swing touch
    contacts[50, LEG_NAMES.index("R2")] = 0.0  # mid-stance lift
    result = analyse(contacts)
    assert result.label == "tripod"
    assert result.legs["R1"].extra_liftoffs == 0
    assert result.legs["R2"].extra_liftoffs == 0


def test_a_foot_that_unloads_before_its_swing_keeps_its_phase() -> None:
    """R3 lifts for 2 steps, lands for 3, then swings (what the simulator's R3 does at MI 0.19): the
    stride starts at the swing, and the unload is counted."""
    contacts = pattern(TRIPOD, 30, 8)
    r3 = LEG_NAMES.index("R3")
    for start in range(30, len(contacts), 30):
        contacts[start - 5 : start - 3, r3] = 0.0
    result = analyse(contacts)
    assert result.legs["R3"].extra_liftoffs >= 6
    assert result.legs["R3"].stride_steps == pytest.approx(30)
    assert result.label == "tripod"


def test_the_controller_threshold_decides_contact() -> None:
    """Only x below (1 - fc_binary_threshold) / 2 = 0.05 is 'no contact': a foot at 0.1 is in stance."""
    contacts = pattern(TRIPOD, 30, 8)
    light = np.where(contacts == 0.0, 0.1, contacts)
    with pytest.raises(GaitAnalysisError, match="no leg completes a stride"):
        analyse(light)
    stricter = ContactThreshold(air_below=0.15, input_weight=5.0, recurrent_weight=2.0)
    assert analyse_contacts(light, DEFAULT_STEP_S, stricter).label == "tripod"


@pytest.mark.parametrize(
    ("contacts", "message"),
    [
        (np.ones((10, 5)), "steps x 6"),
        (np.full((10, 6), 2.0), r"\[0, 1\]"),
        (np.full((10, 6), np.inf), r"\[0, 1\]"),
        (np.full((10, 6), np.nan), "no foot-contact reading for R1, R2, R3, L1, L2, L3"),
        (np.ones((100, 6)), "no leg completes a stride"),
    ],
)
def test_bad_contacts_are_a_clear_error(contacts: np.ndarray, message: str) -> None:
    with pytest.raises(GaitAnalysisError, match=message):
        analyse(contacts)


def test_a_bad_step_length_is_a_clear_error() -> None:
    with pytest.raises(GaitAnalysisError, match="step length"):
        analyse_contacts(pattern(TRIPOD, 30, 8), 0.0, THRESHOLD)


def test_every_template_label_is_a_gait_label() -> None:
    assert {t.label for t in GAIT_TEMPLATES} | {"intermixed"} == set(GAIT_LABELS)
    for t in GAIT_TEMPLATES:
        legs = [leg for group in t.groups for leg in group]
        assert sorted(legs) == sorted(LEG_NAMES), t.label


@settings(max_examples=60, deadline=None)
@given(
    arrays(
        np.float64,
        st.tuples(st.integers(2, 150), st.just(6)),
        elements=st.one_of(st.floats(0.0, 1.0), st.just(np.nan), st.sampled_from([0.0, 1.0])),
    )
)
def test_random_contacts_never_crash(contacts: np.ndarray) -> None:
    try:
        result = analyse(contacts)
    except GaitAnalysisError:
        return
    assert result.label in GAIT_LABELS
    for leg in result.legs.values():
        assert leg.duty_factor is None or 0.0 <= leg.duty_factor <= 1.0
        assert leg.phase is None or 0.0 <= leg.phase < 1.0
    result.as_dict()


# --------------------------------------------------------------------------- the commanded pattern


def test_the_commanded_pattern_shares_the_phase_definition() -> None:
    """The open-loop swing flags analysed here give ``amosctl cpg``'s phases (one definition)."""
    from amosctl.runtime.controller.config import ControllerConfig
    from amosctl.runtime.controller.gait import open_loop_gait

    report = open_loop_gait(ControllerConfig.model_validate({"cpg": {"mi": 0.16}}), 1500)
    result = analyse_swing(report.swing, np.ones_like(report.swing), DEFAULT_STEP_S)
    assert result.label == "tripod"
    for name in LEG_NAMES:
        assert result.legs[name].phase == pytest.approx(report.phase[name], abs=0.02)


def test_the_analysis_room_imports_only_numpy_and_the_shared_types() -> None:
    allowed = ("numpy", "amosctl.robot", "amosctl.errors", "amosctl.analysis", "__future__", "math")
    allowed += ("dataclasses", "typing", "collections")
    room = Path(__file__).resolve().parents[2] / "amosctl" / "analysis"
    for path in room.glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                names = [node.module or ""]
            for name in names:
                assert name.split(".")[0] in {a.split(".")[0] for a in allowed}, (path.name, name)
                assert not name.startswith("amosctl.") or name.startswith(allowed[1:4]), (path.name, name)


# --------------------------------------------------------------------------- from a log


def _write_log(path: Path, contacts: np.ndarray, *, park_at: int | None = None) -> Path:
    from amosctl.robot import MotorCommand, SensorReading
    from amosctl.runtime.log import LogWriter

    meta = {"profile": "flat", "calibration": "none", "driver": "sim", "world": "flat", "seed": "0"}
    with LogWriter(path, meta, ["mi", "cpg.C1"]) as w:
        for k, row in enumerate(contacts):
            t = k * DEFAULT_STEP_S
            if k == park_at:
                w.write_event(t, "park", {"step": k, "steps": 10})
            sensors = SensorReading(t=t, foot_contact=np.asarray(row, dtype=np.float64))
            w.write_step(k, t, sensors, MotorCommand.neutral(), np.array([0.19, math.sin(k / 3.0)]))
    return path


def test_a_log_is_analysed_up_to_its_park(tmp_path: Path) -> None:
    from amosctl.app.gait import analyse_gait

    contacts = pattern(TRIPOD, 30, 8, cycles=10)
    contacts[250:] = 1.0  # the park: all feet down
    result = analyse_gait(_write_log(tmp_path / "tripod.mcap", contacts, park_at=250), skip_s=1.0)
    assert result.analysis.label == "tripod"
    assert result.mi == pytest.approx(0.19)
    assert result.end_t < 250 * DEFAULT_STEP_S
    assert result.as_dict()["label"] == "tripod"


def test_a_log_without_contacts_is_a_clear_error(tmp_path: Path) -> None:
    from amosctl.app.gait import analyse_gait

    log = _write_log(tmp_path / "blind.mcap", np.full((200, 6), np.nan))
    with pytest.raises(AmosError, match="no foot-contact reading"):
        analyse_gait(log, skip_s=0.0)


def test_a_truncated_log_is_a_clear_error(tmp_path: Path) -> None:
    from amosctl.app.gait import analyse_gait

    log = _write_log(tmp_path / "whole.mcap", pattern(TRIPOD, 30, 8, cycles=10))
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(log.read_bytes()[: log.stat().st_size // 2])
    with pytest.raises(AmosError, match="cut.mcap"):
        analyse_gait(cut)


def test_the_command_prints_json_and_a_diagram(tmp_path: Path) -> None:
    import json

    from typer.testing import CliRunner

    from amosctl.cli import app

    log = _write_log(tmp_path / "tripod.mcap", pattern(TRIPOD, 30, 8, cycles=10))
    runner = CliRunner()
    out = runner.invoke(app, ["gait", str(log), "--json", "--skip", "1"])
    assert out.exit_code == 0, out.output
    assert json.loads(out.output)["label"] == "tripod"
    table = runner.invoke(app, ["gait", str(log), "--skip", "1"])
    assert table.exit_code == 0, table.output
    assert "gait diagram" in table.output and "█" in table.output


# --------------------------------------------------------------------------- on the simulator


def _walk(tmp_path: Path, mi: float, duration_s: float) -> GaitAnalysis:
    from amosctl.app import RunRequest, run
    from amosctl.app.gait import analyse_gait

    log = tmp_path / f"mi-{mi}.mcap"
    result = run(RunRequest(profile="flat", mi=mi, duration_s=duration_s, log=str(log)))
    assert not result.summary.as_dict()["fell"]
    return analyse_gait(log).analysis


@pytest.mark.slow
@pytest.mark.parametrize(
    ("mi", "duration_s", "label"),
    [(0.02, 40.0, "wave"), (0.04, 30.0, "wave"), (0.09, 20.0, "caterpillar"), (0.12, 20.0, "intermixed"),
     (0.15, 20.0, "tripod"), (0.16, 20.0, "tripod")],
)  # fmt: skip
def test_the_simulator_walks_the_papers_gait(
    tmp_path: Path, mi: float, duration_s: float, label: str
) -> None:
    """Figures 4 and A3: wave at MI 0.02 and 0.04, caterpillar at 0.09, intermixed at 0.12, tripod at 0.15
    and 0.16, measured from the simulated foot contacts."""
    gait = _walk(tmp_path, mi, duration_s)
    assert gait.label == label
    if label == "wave":
        assert min(leg.duty_factor for leg in gait.legs.values()) > 0.8


@pytest.mark.slow
def test_the_tetrapod_has_a_loose_third_pair(tmp_path: Path) -> None:
    """MI 0.06, the paper's tetrapod: R3-L2 and R2-L1 swing together and at most two legs swing at once,
    but R1 and L3 lift a quarter cycle apart (over the 0.2 spread tolerance), so the label is intermixed.
    The delay lines cause it, not the body: the commanded pattern has the same spread, since R1 lags R3 by
    2 tau and L3 by tau_L = 3 tau, which is tau / period = 16 / 60 of a cycle apart."""
    gait = _walk(tmp_path, 0.06, 25.0)
    tetrapod = next(f for f in gait.fits if f.label == "tetrapod" and f.groups[0] == ("R3", "L2"))
    first, second, third = tetrapod.spreads
    assert first is not None and second is not None and third is not None
    assert max(first, second) < 0.12
    assert 0.2 < third < 0.32
    assert tetrapod.overlap < 0.1
    assert gait.label == "intermixed"


@pytest.mark.slow
def test_the_fast_tripod_is_loose_and_r3_unloads(tmp_path: Path) -> None:
    """MI 0.19, the paper's fast tripod: on this body the lift-offs of each tripod group spread over
    about 0.22 cycles (commanded 0.215: the delay lines give an exact tripod only at a period of
    2 tau = 32 steps, MI about 0.16), over the 0.2 tolerance, so the label is intermixed with tripod
    nearest; and R3 unloads once a cycle, for a few steps before its swing, while L1 is lifting."""
    gait = _walk(tmp_path, 0.19, 20.0)
    assert gait.label == "intermixed"
    assert gait.nearest == "tripod"
    assert gait.group_spread is not None and 0.2 < gait.group_spread < 0.3
    r3 = gait.legs["R3"]
    assert r3.extra_liftoffs >= 0.8 * r3.strides
