"""Profile loading: extends chains, deep merge, and errors that name the file, the key and the range."""

from __future__ import annotations

from pathlib import Path

import pytest
from cli_helpers import run_amosctl
from hypothesis import given, settings
from hypothesis import strategies as st

from amosctl.errors import ConfigError
from amosctl.profile import load_profile
from amosctl.robot import DEFAULT_STEP_S


def _write(tmp: Path, name: str, text: str) -> Path:
    path = tmp / name
    path.write_text(text, encoding="utf-8")
    return path


def _error(path: Path) -> ConfigError:
    with pytest.raises(ConfigError) as info:
        load_profile(path)
    return info.value


def test_shipped_profiles_load_and_differ_as_documented() -> None:
    flat = load_profile("flat").profile
    rough = load_profile("rough").profile
    climb = load_profile("climb").profile
    assert flat.loop.step_s == DEFAULT_STEP_S
    assert flat.gait_mi(flat.walk.gait) == 0.19
    assert rough.gait_mi(rough.walk.gait) == 0.06
    # rough names its ground, whose [terrain_lift] lifts the body; flat keeps it low
    assert rough.walk.terrain == "rough" and flat.walk.terrain is None
    assert rough.terrain_lift["rough"] > flat.terrain_lift["hard"] == flat.controller.mapping.body_lift_deg
    assert rough.run.world == "rough"
    # a slow wave gait (MI below the tetrapod's), the body lifted for the step edge
    assert climb.gait_mi(climb.walk.gait) < rough.gait_mi(rough.walk.gait)
    assert climb.controller.mapping.body_lift_deg > flat.controller.mapping.body_lift_deg
    assert climb.controller.backbone.enabled and not flat.controller.backbone.enabled
    # inherited from flat, untouched by rough
    assert rough.terrain_gaits["loose"] == "fast_wave"
    assert rough.gaits == flat.gaits


def test_unknown_key_names_file_key_and_the_keys_allowed(tmp_path: Path) -> None:
    path = _write(tmp_path, "p.toml", "[loop]\nstep_ss = 0.03\n")
    err = _error(path)
    assert err.exit_code == 2
    assert err.file == str(path)
    assert err.field == "loop.step_ss"
    assert "unknown key" in err.message
    assert "step_s" in (err.allowed or "")


def test_wrong_type(tmp_path: Path) -> None:
    err = _error(_write(tmp_path, "p.toml", '[loop]\nwatchdog_s = "soon"\n'))
    assert err.field == "loop.watchdog_s"
    assert "soon" in err.message


def test_out_of_range_gives_the_range(tmp_path: Path) -> None:
    err = _error(_write(tmp_path, "p.toml", "[loop]\nstep_s = 2.0\n"))
    assert err.field == "loop.step_s"
    assert err.allowed is not None and ">= 0.005" in err.allowed and "<= 0.5" in err.allowed


def test_controller_section_errors_are_dotted(tmp_path: Path) -> None:
    err = _error(_write(tmp_path, "p.toml", "[controller.motor]\ntau = 0\n"))
    assert err.field == "controller.motor.tau"
    assert ">= 1" in (err.allowed or "")


def test_gait_mi_out_of_range(tmp_path: Path) -> None:
    err = _error(_write(tmp_path, "p.toml", "[gaits]\nzoom = 0.9\n"))
    assert err.field == "gaits.zoom"
    assert "<= 0.5" in (err.allowed or "")


def test_unknown_gait_reference_lists_the_gaits(tmp_path: Path) -> None:
    err = _error(_write(tmp_path, "p.toml", 'extends = "flat"\n[terrain_gaits]\nrough = "gallop"\n'))
    assert err.field == "terrain_gaits.rough"
    assert err.file == str(tmp_path / "p.toml")
    assert "tetrapod" in (err.allowed or "")


def test_every_classifier_class_needs_a_gait(tmp_path: Path) -> None:
    text = 'extends = "flat"\n[terrain]\nclasses = ["hard", "loose", "rough", "vegetated", "snow"]\n'
    err = _error(_write(tmp_path, "p.toml", text))
    assert err.field == "terrain_gaits.snow"


def test_terrain_lift_covers_every_class_within_range_and_walk_terrain_names_one(tmp_path: Path) -> None:
    text = 'extends = "flat"\n[terrain]\nclasses = ["hard", "loose", "rough", "vegetated", "snow"]\n'
    err = _error(_write(tmp_path, "p.toml", text + '[terrain_gaits]\nsnow = "tetrapod"\n'))
    assert err.field == "terrain_lift.snow"
    err = _error(_write(tmp_path, "p.toml", 'extends = "flat"\n[terrain_lift]\nrough = 70.0\n'))
    assert err.field == "terrain_lift.rough" and "<= 60" in (err.allowed or "")
    err = _error(_write(tmp_path, "p.toml", 'extends = "flat"\n[walk]\nterrain = "lava"\n'))
    assert err.field == "walk.terrain" and "rough" in (err.allowed or "")


def test_bad_extends_names_the_extending_file(tmp_path: Path) -> None:
    path = _write(tmp_path, "p.toml", 'extends = "no-such-profile"\n')
    err = _error(path)
    assert err.file == str(path)
    assert err.field == "extends"
    assert "flat" in (err.allowed or "")  # the shipped names


def test_extends_wrong_type(tmp_path: Path) -> None:
    err = _error(_write(tmp_path, "p.toml", "extends = 3\n"))
    assert err.field == "extends"


def test_extends_cycle_detected(tmp_path: Path) -> None:
    _write(tmp_path, "a.toml", 'extends = "./b.toml"\n')
    _write(tmp_path, "b.toml", 'extends = "./c.toml"\n')
    _write(tmp_path, "c.toml", 'extends = "./a.toml"\n')
    err = _error(tmp_path / "a.toml")
    assert "cycle" in err.message
    assert "a.toml -> b.toml -> c.toml -> a.toml" in err.message


def test_error_in_parent_names_the_parent_file(tmp_path: Path) -> None:
    base = _write(tmp_path, "base.toml", "[safety]\npark_time_s = -1\n")
    child = _write(tmp_path, "child.toml", 'extends = "./base.toml"\n[loop]\nfault_limit = 3\n')
    err = _error(child)
    assert err.file == str(base)
    assert err.field == "safety.park_time_s"


def test_deep_merge_keeps_sibling_keys(tmp_path: Path) -> None:
    _write(tmp_path, "base.toml", 'extends = "flat"\n[loop]\nwatchdog_s = 1.25\n[gaits]\nmy_gait = 0.11\n')
    child = _write(tmp_path, "child.toml", 'extends = "base.toml"\n[loop]\nfault_limit = 3\n')
    loaded = load_profile(child)
    p = loaded.profile
    assert p.loop.watchdog_s == 1.25 and p.loop.fault_limit == 3
    assert p.gaits["my_gait"] == 0.11 and p.gaits["tetrapod"] == 0.06
    assert [q.name for q in loaded.chain] == ["flat.toml", "base.toml", "child.toml"]


def test_syntax_error_names_file(tmp_path: Path) -> None:
    path = _write(tmp_path, "p.toml", "[loop\n")
    err = _error(path)
    assert err.file == str(path) and "TOML" in err.message


def test_cli_validate_exit_code_2_and_no_traceback(tmp_path: Path) -> None:
    path = _write(tmp_path, "p.toml", "[safety.park]\nctr = 1.5\n")
    out = run_amosctl("profiles", "validate", str(path))
    assert out.returncode == 2
    assert "Traceback" not in out.stderr + out.stdout
    assert "safety.park.ctr" in out.stderr and "<= 1.0" in out.stderr


def test_cli_validate_good_profile_exit_0() -> None:
    out = run_amosctl("profiles", "validate", "rough")
    assert out.returncode == 0, out.stderr


def test_show_prints_toml_that_loads_back_to_the_same_profile(tmp_path: Path) -> None:
    out = run_amosctl("profiles", "show", "rough")
    assert out.returncode == 0, out.stderr
    copy = _write(tmp_path, "copy.toml", out.stdout)
    assert load_profile(copy).profile == load_profile("rough").profile


def test_list_json_names_the_shipped_profiles() -> None:
    import json

    out = run_amosctl("profiles", "list", "--json")
    assert out.returncode == 0, out.stderr
    rows = {r["name"]: r for r in json.loads(out.stdout)}
    assert {"flat", "rough", "climb"} <= set(rows)
    assert rows["rough"]["extends"] == "flat" and rows["rough"]["gait"] == "tetrapod"


_keys = st.sampled_from(["a", "b", "c", "d"])
_leaf = st.one_of(
    st.integers(-5, 5), st.booleans(), st.text("xyz", max_size=3), st.lists(st.integers(0, 3), max_size=3)
)
_tables = st.recursive(_leaf, lambda inner: st.dictionaries(_keys, inner, max_size=4), max_leaves=12)


def _expected_merge(base: object, over: object) -> object:
    """Reference semantics of extends: tables merge key by key, anything else is replaced."""
    if isinstance(base, dict) and isinstance(over, dict):
        out = dict(base)
        for k, v in over.items():
            out[k] = _expected_merge(base[k], v) if k in base else v
        return out
    return over


@pytest.mark.slow
@settings(max_examples=200, deadline=None)
@given(st.dictionaries(_keys, _tables, max_size=4), st.dictionaries(_keys, _tables, max_size=4))
def test_deep_merge_semantics(base: dict, over: dict) -> None:
    import copy

    from amosctl.profile import _merge

    merged = copy.deepcopy(base)
    origin: dict[str, Path] = {}
    _merge(merged, copy.deepcopy(over), origin, Path("child.toml"), "")
    assert merged == _expected_merge(base, over)

    # every key the child wrote is attributed to the child
    def keys(d: dict, prefix: str = "") -> list[str]:
        out = []
        for k, v in d.items():
            dotted = f"{prefix}.{k}" if prefix else k
            out.append(dotted)
            if isinstance(v, dict):
                out += keys(v, dotted)
        return out

    for key in keys(over):
        assert origin[key] == Path("child.toml")
