"""The one table of tool backends and ``make_tool`` (re-exported by ``app.tools``)."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

from pydantic import TypeAdapter

from app.config import validate_config
from app.tools.config import SerialToolConfig, SimToolConfig, ToolConfig
from app.tools.tool import Tool


def _load_serial(config: Any) -> Tool:
    from app.tools.serial_tool import SerialTool

    return SerialTool(config)


def _load_sim(config: Any) -> Tool:
    from app.tools.sim_tool import SimTool

    return SimTool(config)


# type -> loader. The one place a tool backend is chosen.
TOOL_BACKENDS: dict[str, Callable[[Any], Tool]] = {
    "serial": _load_serial,
    "sim": _load_sim,
}

_ADAPTER: TypeAdapter[SerialToolConfig | SimToolConfig] = TypeAdapter(ToolConfig)


class _ToolSection:
    @staticmethod
    def model_validate(data: Any) -> SerialToolConfig | SimToolConfig:
        return _ADAPTER.validate_python(data)


def make_tool(
    config: SerialToolConfig | SimToolConfig | Mapping[str, Any], source: str = "tool"
) -> Tool:
    """A tool (not yet connected) for a config object or a mapping with ``type:``; a bad
    mapping raises InputError naming ``source`` and the key."""
    if isinstance(config, Mapping):
        checked: Any = validate_config(dict(config), _ToolSection, source)  # type: ignore[type-var]
        cfg: SerialToolConfig | SimToolConfig = checked
    else:
        cfg = config
    return TOOL_BACKENDS[cfg.type](cfg)
