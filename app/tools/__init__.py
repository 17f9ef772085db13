"""The cleaning tool: one ``Tool`` interface, ``serial`` (pyserial) and ``sim`` backends.

from app.tools import make_tool
with make_tool({"type": "serial", "port": "/dev/ttyUSB0"}) as tool:
    tool.enable(); ...; tool.disable()
"""

from __future__ import annotations

from typing import Any

_EXPORTS = {"TOOL_BACKENDS", "ToolConfig", "SerialToolConfig", "SimToolConfig", "make_tool"}


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        from app.tools import backends

        return getattr(backends, name)
    raise AttributeError(f"module 'app.tools' has no attribute {name!r}")


__all__ = sorted(_EXPORTS)
