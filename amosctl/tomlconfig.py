"""Reading TOML into pydantic models with errors a user can act on.

Every data file (profile, world, mission, calibration, MBoard wiring) goes through :func:`load_toml` and
:func:`validate`, so a malformed file always yields a :class:`~amosctl.errors.ConfigError` that names the
file, the dotted key and the allowed range, never a traceback.

Models should set ``model_config = STRICT`` (unknown keys are errors) and declare ranges with
``Field(ge=..., le=..., description=...)``; the range then appears in the message.
"""

from __future__ import annotations

import json
import tomllib
from pathlib import Path
from typing import Any, TypeVar

from pydantic import BaseModel, ConfigDict, ValidationError

from amosctl.errors import ConfigError
from amosctl.limits import MAX_CONFIG_BYTES, MAX_CONFIG_DEPTH, MAX_ERROR_INPUT_CHARS

STRICT = ConfigDict(extra="forbid", validate_assignment=True, frozen=False)
"""Model config for every configuration model: unknown keys are rejected."""

STRICT_FINITE = ConfigDict(extra="forbid", validate_assignment=True, frozen=False, allow_inf_nan=False)
"""STRICT, and every float must be finite: for models whose unbounded numbers (coordinates) would carry
inf or NaN into the simulator, which reports them only as a divergence (docs/limits.md#worlds)."""

M = TypeVar("M", bound=BaseModel)


def load_toml(path: str | Path) -> dict[str, Any]:
    """Read a TOML file; a missing file, a syntax error or a file over the size and nesting bounds
    (:data:`~amosctl.limits.MAX_CONFIG_BYTES`, :data:`~amosctl.limits.MAX_CONFIG_DEPTH`) becomes a
    ConfigError naming the file.

    The file is read at most one byte past the size bound, so a huge (or endless, e.g. a FIFO or
    ``/dev/zero``) file costs no more than a real one.
    """
    p = Path(path)
    try:
        with p.open("rb") as fh:
            raw = fh.read(MAX_CONFIG_BYTES + 1)
    except FileNotFoundError:
        raise ConfigError("file not found", file=p) from None
    except OSError as exc:
        raise ConfigError(f"cannot read file: {exc}", file=p) from None
    if len(raw) > MAX_CONFIG_BYTES:
        raise ConfigError(
            "file too large for a configuration file", file=p, allowed=f"<= {MAX_CONFIG_BYTES} bytes"
        )
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"cannot read file: {exc}", file=p) from None
    return parse_toml(text, p)


def parse_toml(text: str, source: str | Path, max_bytes: int = MAX_CONFIG_BYTES) -> dict[str, Any]:
    """Parse TOML text from a file or a log's metadata (``source`` names it in errors), within the size
    and nesting bounds of docs/limits.md#configuration-files.

    ``tomllib`` parses nested arrays and inline tables recursively, so a few hundred ``[`` exhaust the
    interpreter's stack; a dotted header ``[a.b.c...]`` thousands of keys deep parses, but every later
    recursive walk (merge, deepcopy, validation) would then fail. Both are refused here, by depth.
    """
    if len(text) > max_bytes or len(text.encode("utf-8")) > max_bytes:
        raise ConfigError("TOML text too large", file=source, allowed=f"<= {max_bytes} bytes")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"not valid TOML: {exc}", file=source) from None
    except RecursionError:
        raise ConfigError(
            "arrays or tables nested too deeply", file=source, allowed=f"<= {MAX_CONFIG_DEPTH} levels"
        ) from None
    check_depth(data, source)
    return data


def parse_json(text: str, source: str | Path, max_bytes: int) -> Any:
    """Parse JSON configuration text (a log's ``profile_json``) within the same size and nesting bounds
    as TOML: ``json.loads`` also recurses per nesting level."""
    if len(text) > max_bytes or len(text.encode("utf-8")) > max_bytes:
        raise ConfigError("JSON text too large", file=source, allowed=f"<= {max_bytes} bytes")
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ConfigError(f"not JSON: {exc}", file=source) from None
    except RecursionError:
        raise ConfigError(
            "arrays or objects nested too deeply", file=source, allowed=f"<= {MAX_CONFIG_DEPTH} levels"
        ) from None
    check_depth(data, source)
    return data


def nesting_depth(value: Any, limit: int = MAX_CONFIG_DEPTH) -> int:
    """How deeply dicts and lists nest in ``value`` (a scalar is 0), counted without recursion and
    stopping once past ``limit``, so any parsed document can be measured."""
    deepest = 0
    stack: list[tuple[Any, int]] = [(value, 0)]
    while stack:
        item, depth = stack.pop()
        if isinstance(item, dict):
            children: Any = item.values()
        elif isinstance(item, list | tuple):
            children = item
        else:
            continue
        depth += 1
        deepest = max(deepest, depth)
        if deepest > limit:
            return deepest
        stack.extend((child, depth) for child in children)
    return deepest


def check_depth(data: Any, source: str | Path) -> None:
    """Raise a ConfigError if ``data`` nests deeper than :data:`~amosctl.limits.MAX_CONFIG_DEPTH`."""
    if nesting_depth(data) > MAX_CONFIG_DEPTH:
        raise ConfigError(
            "arrays or tables nested too deeply", file=source, allowed=f"<= {MAX_CONFIG_DEPTH} levels"
        )


def short_repr(value: Any) -> str:
    """``repr(value)``, cut to :data:`~amosctl.limits.MAX_ERROR_INPUT_CHARS` (an offending value may be
    a list of millions of items; an error repeats only its start)."""
    if isinstance(value, list | tuple | dict) and len(value) > MAX_ERROR_INPUT_CHARS:
        return f"a {type(value).__name__} of {len(value)} items"
    text = repr(value)
    if len(text) > MAX_ERROR_INPUT_CHARS:
        text = text[:MAX_ERROR_INPUT_CHARS] + f"... ({len(text)} characters)"
    return text


def _allowed_range(model: type[BaseModel], loc: tuple[Any, ...]) -> str | None:
    """Describe the constraints of the field at ``loc`` (ge/le/gt/lt, literal choices), if found."""
    current: Any = model
    info = None
    for part in loc:
        fields = getattr(current, "model_fields", None)
        if fields is None or not isinstance(part, str) or part not in fields:
            return None
        info = fields[part]
        annotation = info.annotation
        args = getattr(annotation, "__args__", ())
        nested = [a for a in (annotation, *args) if isinstance(a, type) and issubclass(a, BaseModel)]
        current = nested[0] if nested else None
    if info is None:
        return None
    bounds = []
    for meta in info.metadata:
        for attr, sym in (("ge", ">="), ("gt", ">"), ("le", "<="), ("lt", "<")):
            value = getattr(meta, attr, None)
            if value is not None:
                bounds.append(f"{sym} {value}")
    return ", ".join(bounds) or None


def format_validation_error(
    exc: ValidationError, model: type[BaseModel], file: str | Path | None, prefix: str = ""
) -> ConfigError:
    """Turn the first pydantic error into a ConfigError naming file, dotted key and allowed range."""
    err = exc.errors()[0]
    loc = tuple(err.get("loc", ()))
    key = ".".join(str(p) for p in loc)
    if prefix:
        key = f"{prefix}.{key}" if key else prefix
    kind = err.get("type", "")
    if kind == "extra_forbidden":
        message = "unknown key"
        parent = loc[:-1]
        fields = _fields_at(model, parent)
        allowed = ", ".join(sorted(fields)) if fields else None
    else:
        message = err.get("msg", "invalid value")
        if "input" in err and kind != "missing":
            message += f", got {short_repr(err['input'])}"
        allowed = _allowed_range(model, loc)
    more = len(exc.errors()) - 1
    if more > 0:
        message += f" (and {more} more error{'s' if more > 1 else ''})"
    return ConfigError(message, file=file, field=key or None, allowed=allowed)


def _fields_at(model: type[BaseModel], loc: tuple[Any, ...]) -> list[str]:
    current: Any = model
    for part in loc:
        fields = getattr(current, "model_fields", None)
        if fields is None or part not in fields:
            return []
        annotation = fields[part].annotation
        args = getattr(annotation, "__args__", ())
        nested = [a for a in (annotation, *args) if isinstance(a, type) and issubclass(a, BaseModel)]
        if not nested:
            return []
        current = nested[0]
    return list(getattr(current, "model_fields", {}))


def validate(model: type[M], data: Any, file: str | Path | None = None, prefix: str = "") -> M:
    """Validate ``data`` as ``model``; on failure raise a ConfigError (see module docstring)."""
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        raise format_validation_error(exc, model, file, prefix) from None


def load_model(model: type[M], path: str | Path) -> M:
    """Load and validate a TOML file as ``model``."""
    return validate(model, load_toml(path), file=path)


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float):
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)  # a JSON string is a valid TOML basic string
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise TypeError(f"no TOML form for {type(value).__name__}")


def dumps(data: dict[str, Any], prefix: str = "") -> str:
    """The one TOML writer of amosctl (resolved profiles, calibrations): a table's scalars and arrays
    first, then its sub-tables as ``[prefix.key]``; None values are left out (TOML has no null)."""
    lines: list[str] = []
    tables: list[tuple[str, dict[str, Any]]] = []
    for key, value in data.items():
        if value is None:
            continue
        if isinstance(value, dict):
            tables.append((key, value))
        else:
            lines.append(f"{key} = {_toml_value(value)}")
    out = ""
    if lines:
        out += (f"[{prefix}]\n" if prefix else "") + "\n".join(lines) + "\n\n"
    for key, table in tables:
        out += dumps(table, f"{prefix}.{key}" if prefix else key)
    return out
