"""Property tests: a profile with any one value replaced by anything, or a file of any text, is either
accepted or rejected with a ConfigError that names the file and the section of the offending key; never
another exception (which would reach the user as a traceback)."""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from amosctl.errors import ConfigError
from amosctl.profile import Profile, load_profile, validate_profile


def _leaves(table: dict[str, Any], prefix: tuple[str, ...] = ()) -> list[tuple[str, ...]]:
    out: list[tuple[str, ...]] = []
    for key, value in table.items():
        if isinstance(value, dict) and value:
            out += _leaves(value, (*prefix, key))
        else:
            out.append((*prefix, key))
    return out


_BASE = load_profile("rough").profile.model_dump(mode="json")
_KEYS = _leaves(_BASE)

_scalars = (
    st.none()
    | st.booleans()
    | st.integers(-(10**12), 10**12)
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=12)
)
_values = st.recursive(_scalars, lambda inner: st.lists(inner, max_size=4) | st.dictionaries(
    st.text(max_size=6), inner, max_size=3), max_leaves=6)  # fmt: skip


@pytest.mark.slow
@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.sampled_from(_KEYS), _values)
def test_one_bad_value_is_a_config_error_naming_file_and_section(key: tuple[str, ...], value: Any) -> None:
    data = copy.deepcopy(_BASE)
    table = data
    for part in key[:-1]:
        table = table[part]
    table[key[-1]] = value
    try:
        profile = validate_profile(data, {}, Path("fuzz.toml"))
    except ConfigError as exc:
        assert exc.file == "fuzz.toml"
        assert exc.field is not None and exc.field.split(".")[0] == key[0], (exc.field, key)
        assert str(exc).startswith("fuzz.toml: ")
    else:
        assert isinstance(profile, Profile)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.text(max_size=200))
def test_any_file_text_loads_or_is_a_config_error(tmp_path: Path, text: str) -> None:
    path = tmp_path / "any.toml"
    path.write_text(text, encoding="utf-8")
    try:
        load_profile(path)
    except ConfigError as exc:
        assert str(path) in str(exc)
