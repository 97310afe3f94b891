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

STRICT = ConfigDict(extra="forbid", validate_assignment=True, frozen=False)
"""Model config for every configuration model: unknown keys are rejected."""

M = TypeVar("M", bound=BaseModel)


def load_toml(path: str | Path) -> dict[str, Any]:
    """Read a TOML file; a missing file or a syntax error becomes a ConfigError naming the file."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError("file not found", file=p) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"cannot read file: {exc}", file=p) from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"not valid TOML: {exc}", file=p) from None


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
            message += f", got {err['input']!r}"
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
