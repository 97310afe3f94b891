"""Hostile configuration files: deep nesting, deep dotted headers, huge files and huge "allowed" lists are
refused with a ConfigError (exit 2) naming the file, never a traceback, and in bounded time
(docs/limits.md#configuration-files)."""

from __future__ import annotations

import json
import time
from pathlib import Path

import pytest
from cli_helpers import run_amosctl
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from amosctl.app.compose import profile_from_log
from amosctl.errors import ConfigError, cap_allowed
from amosctl.limits import MAX_ALLOWED_LISTED, MAX_CONFIG_BYTES, MAX_CONFIG_DEPTH
from amosctl.profile import load_profile
from amosctl.tomlconfig import load_toml, nesting_depth

DEEP_ARRAYS = "a = " + "[" * 500 + "]" * 500 + "\n"  # about 1 KB


def _write(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


@pytest.mark.slow
@pytest.mark.parametrize(
    "args",
    [
        ("profiles", "validate", "{f}"),
        ("sim-check", "--world", "{f}", "--seconds", "0.1"),
        ("run", "--mission", "{f}"),
        ("run", "--calibration", "{f}", "--duration", "0.1"),
    ],
    ids=["profile", "world", "mission", "calibration"],
)
def test_deeply_nested_arrays_are_a_config_error(tmp_path: Path, args: tuple[str, ...]) -> None:
    path = _write(tmp_path, "deep.toml", DEEP_ARRAYS)
    proc = run_amosctl(*(a.format(f=path) for a in args), cwd=tmp_path, flat_stderr=True)
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    assert "deep.toml" in proc.stderr and "nested too deeply" in proc.stderr
    assert f"<= {MAX_CONFIG_DEPTH} levels" in proc.stderr


def test_dotted_header_5000_keys_deep_with_extends(tmp_path: Path) -> None:
    header = ".".join(f"k{i}" for i in range(5000))
    path = _write(tmp_path, "dotted.toml", f'extends = "flat"\n[{header}]\nx = 1\n')
    with pytest.raises(ConfigError, match="nested too deeply") as info:
        load_profile(path)
    assert info.value.file == str(path)


def test_huge_profile_is_refused_by_size_quickly(tmp_path: Path) -> None:
    path = tmp_path / "huge.toml"
    with path.open("w", encoding="utf-8") as fh:
        fh.write('[walk]\ngait = "nope"\n[gaits]\n')
        n = 0
        while fh.tell() < 50 * 1024 * 1024:
            fh.write("".join(f"g{n + i} = 0.1\n" for i in range(10_000)))
            n += 10_000
    start = time.monotonic()
    with pytest.raises(ConfigError, match="too large") as info:
        load_profile(path)
    assert time.monotonic() - start < 2.0
    assert info.value.allowed == f"<= {MAX_CONFIG_BYTES} bytes"


def test_many_gaits_error_lists_a_bounded_number(tmp_path: Path) -> None:
    gaits = "".join(f"g{i} = 0.1\n" for i in range(5000))
    path = _write(tmp_path, "many.toml", f'extends = "flat"\n[walk]\ngait = "nope"\n[gaits]\n{gaits}')
    with pytest.raises(ConfigError, match="unknown gait") as info:
        load_profile(path)
    allowed = info.value.allowed or ""
    assert allowed.count(", ") == MAX_ALLOWED_LISTED  # the listed names and the "... (and N more)"
    assert allowed.endswith(f"(and {5000 + 8 + 1 - MAX_ALLOWED_LISTED} more)")  # + flat's 8 gaits, auto
    assert len(str(info.value)) < 1000


def test_cap_allowed_keeps_short_lists() -> None:
    assert cap_allowed("a, b, c") == "a, b, c"
    assert cap_allowed(", ".join(f"R{i}" for i in range(5000)), 2) == "R0, R1, ... (and 4998 more)"


def test_log_metadata_deep_json_and_toml_are_config_errors() -> None:
    deep_json = "[" * 100_000 + "]" * 100_000
    with pytest.raises(ConfigError, match="nested too deeply"):
        profile_from_log({"profile_json": deep_json}, "x.mcap")
    good = json.dumps(load_profile("flat").profile.model_dump(mode="json"))
    with pytest.raises(ConfigError, match="nested too deeply"):
        profile_from_log({"profile_json": good, "calibration_toml": DEEP_ARRAYS}, "x.mcap")


_fragments = st.sampled_from(["[", "]", "{", "}", "a=", "a.b", ",", "1", "\n", "[[t]]\n", "x = ", '"', " "])


@pytest.mark.slow
@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    depth=st.integers(0, 3000),
    opener=st.sampled_from(["[", "{a=", "[{b=", "{a=["]),
    noise=st.lists(_fragments, max_size=20),
)
def test_random_nesting_never_a_traceback(tmp_path: Path, depth: int, opener: str, noise: list[str]) -> None:
    closer = {"[": "]", "{a=": "}", "[{b=": "}]", "{a=[": "]}"}[opener]
    text = "k = " + opener * depth + "".join(noise) + closer * depth + "\n"
    path = _write(tmp_path, "n.toml", text)
    try:
        data = load_toml(path)
    except ConfigError as exc:
        assert exc.file == str(path)
    else:
        assert nesting_depth(data) <= MAX_CONFIG_DEPTH


@pytest.mark.slow
@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(keys=st.integers(1, 6000))
def test_random_dotted_depth_never_a_traceback(tmp_path: Path, keys: int) -> None:
    path = _write(tmp_path, "d.toml", "[" + ".".join(["k"] * keys) + "]\n")
    try:
        data = load_toml(path)
    except ConfigError as exc:
        assert "nested too deeply" in exc.message
    else:
        assert nesting_depth(data) <= MAX_CONFIG_DEPTH
