"""The simulated tool: same interface and faults as the serial one."""

from __future__ import annotations

import pytest

from app.tools import TOOL_BACKENDS, make_tool
from app.tools.sim_tool import SimTool
from app.tools.tool import ToolError, ToolFaultError


def test_backend_table_is_explicit() -> None:
    assert set(TOOL_BACKENDS) == {"serial", "sim"}
    assert isinstance(make_tool({"type": "sim"}), SimTool)


def test_enable_disable_status() -> None:
    with make_tool({"type": "sim", "speed_rpm": 8000}) as tool:
        tool.enable()
        assert tool.running and tool.status().speed_rpm == 8000
        tool.disable()
        assert not tool.running and not tool.status().running
        with pytest.raises(ToolError, match="outside"):
            tool.set_speed(1e6)


def test_injected_faults() -> None:
    tool = SimTool()
    tool.connect()
    tool.enable()
    tool.inject_fault("7 stall")
    assert not tool.running
    with pytest.raises(ToolFaultError, match="7 stall"):
        tool.status()
    tool.disable()
    tool.clear_fault()
    tool.inject_fault(on_enable=True)
    with pytest.raises(ToolFaultError, match="overtemp"):
        tool.enable()
    assert not tool.running
