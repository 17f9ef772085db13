"""Typed configuration loaded from YAML and validated.

Every config model forbids unknown keys, so a misspelt key is an error rather than a silently
ignored setting. Errors name the file, the key path, what was expected and what came.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, TypeVar

import yaml
from pydantic import BaseModel, ConfigDict, ValidationError

from app.errors import InputError


class Config(BaseModel):
    """Base for config objects: unknown keys are errors, values are immutable."""

    model_config = ConfigDict(extra="forbid", frozen=True)


C = TypeVar("C", bound=BaseModel)


def _describe(error: dict[str, Any]) -> str:
    key = ".".join(str(part) for part in error["loc"]) or "<top level>"
    given = error.get("input")
    kind = error["type"]
    if kind == "missing":
        return f"{key}: missing (required)"
    if kind == "extra_forbidden":
        return f"{key}: unknown key"
    if kind in ("union_tag_invalid", "union_tag_not_found"):
        expected = error.get("ctx", {}).get("expected_tags", "")
        return f"{key}: unknown or missing type (expected one of {expected}), got {given!r:.60}"
    return f"{key}: {error['msg'].lower()}, got {given!r:.60}"


def validate_config(data: Any, model: type[C], source: str | os.PathLike[str]) -> C:
    """Validate a parsed mapping against ``model``; InputError names the first bad key."""
    try:
        return model.model_validate(data if data is not None else {})
    except ValidationError as exc:
        errors = exc.errors()
        extra = f" (and {len(errors) - 1} more)" if len(errors) > 1 else ""
        raise InputError(f"{source}: {_describe(errors[0])}{extra}") from None


def load_yaml(path: str | os.PathLike[str]) -> Any:
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{p}: config file not found")
    try:
        return yaml.safe_load(p.read_text())
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise InputError(f"{p}: expected YAML, could not parse it ({first})") from None


def load_config(path: str | os.PathLike[str], model: type[C]) -> C:
    """Read a YAML file into a validated config object."""
    return validate_config(load_yaml(path), model, path)
