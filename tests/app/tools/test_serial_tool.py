"""The serial tool driver against a fake device on a pty pair (and pyserial's loop://)."""

from __future__ import annotations

import time
from collections.abc import Iterator

import pytest

from app.errors import DeviceError, InputError
from app.tools import make_tool
from app.tools.config import SerialToolConfig
from app.tools.serial_tool import SerialTool, checksum, frame, parse_status, unframe
from app.tools.tool import (
    SerialPortNotFoundError,
    ToolFaultError,
    ToolNotConnectedError,
    ToolProtocolError,
    ToolStatus,
    ToolTimeoutError,
)
from tests.support.fake_tool import FakeToolDevice

pytestmark = pytest.mark.timeout(30)


@pytest.fixture
def device() -> Iterator[FakeToolDevice]:
    with FakeToolDevice() as dev:
        yield dev


def _tool(dev: FakeToolDevice, **kw: object) -> SerialTool:
    tool = make_tool({"type": "serial", "port": dev.port, "timeout_s": 0.3, **kw})
    assert isinstance(tool, SerialTool)
    return tool


def test_framing_and_checksum() -> None:
    assert checksum("EN 1") == f"{ord('E') ^ ord('N') ^ ord(' ') ^ ord('1'):02X}"
    assert frame("EN 1", True) == f"EN 1*{checksum('EN 1')}\n".encode()
    assert unframe(b"OK\r\n", False) == "OK"
    assert unframe(f"OK*{checksum('OK')}\n".encode(), True) == "OK"
    with pytest.raises(ToolProtocolError, match="checksum"):
        unframe(b"OK*00\n", False)
    with pytest.raises(ToolProtocolError, match="checksum missing"):
        unframe(b"OK\n", True)


def test_parse_status() -> None:
    assert parse_status("STAT RUN 12000 OK") == ToolStatus(True, 12000.0, None)
    assert parse_status("STAT STOP 0 FLT 3 overtemp") == ToolStatus(False, 0.0, "3 overtemp")
    for bad in ("STAT", "STAT SPIN 1 OK", "STAT RUN fast OK", "STAT RUN 1 MAYBE"):
        with pytest.raises(ToolProtocolError):
            parse_status(bad)


def test_connect_enable_status_disable(device: FakeToolDevice) -> None:
    with _tool(device, speed_rpm=9000) as tool:
        assert tool.identity == "FAKESPINDLE 1.0"
        assert device.received[:2] == ["ID?", "EN 0"]  # stopped first on connect
        tool.enable()
        assert device.enabled and device.set_speed == 9000 and tool.running
        st = tool.status()
        assert st.running and st.speed_rpm == 9000 and st.fault is None
        tool.disable()
        assert not device.enabled and not tool.running
    assert device.received[-1] == "EN 0"  # disconnect switches it off again


def test_enable_waits_for_spin_up(device: FakeToolDevice) -> None:
    device.spin_up_polls = 3
    with _tool(device) as tool:
        tool.enable()
        assert device.received.count("STAT?") >= 4


def test_fault_raises_and_the_tool_ends_off(device: FakeToolDevice) -> None:
    with _tool(device) as tool:
        tool.enable()
        device.fault = "3 overtemp"
        with pytest.raises(ToolFaultError, match="fault 3 overtemp"):
            tool.status()
        tool.disable()  # accepted with a fault latched
        assert not device.enabled
        with pytest.raises(ToolFaultError, match=r"fault 3 overtemp \(to 'SPD 12000'\)"):
            tool.enable()
        assert not device.enabled and device.received[-1] == "EN 0"
        tool.clear_fault()
        tool.enable()
        assert device.enabled
    assert issubclass(ToolFaultError, DeviceError)


def test_silent_device_times_out(device: FakeToolDevice) -> None:
    with _tool(device) as tool:
        device.silent = True
        t0 = time.monotonic()
        with pytest.raises(ToolTimeoutError, match=r"no answer to 'STAT\?' within 0.3 s"):
            tool.status()
        assert 0.25 < time.monotonic() - t0 < 1.0


def test_checksummed_line() -> None:
    with FakeToolDevice(checksum=True) as dev, _tool(dev, checksum=True) as tool:
        tool.enable()
        assert tool.status().running
        dev.corrupt_checksum = True
        with pytest.raises(ToolProtocolError, match="checksum"):
            tool.status()


def test_unknown_reply_is_a_protocol_error() -> None:
    # loop:// echoes what was sent: the "answer" to ID? is ID? itself
    tool = SerialTool(SerialToolConfig(port="loop://", timeout_s=0.2))
    with pytest.raises(ToolProtocolError, match="expected 'ID <model> <firmware>'"):
        tool.connect()
    assert not tool.is_connected


def test_missing_port_and_bad_config_are_input_errors() -> None:
    with pytest.raises(
        SerialPortNotFoundError, match=r"tool\.port: serial port '/dev/nonexistent-tty' not found"
    ):
        make_tool({"type": "serial", "port": "/dev/nonexistent-tty"}).connect()
    assert issubclass(SerialPortNotFoundError, InputError)
    with pytest.raises(InputError, match="unknown or missing type"):
        make_tool({"type": "laser"})
    with pytest.raises(InputError, match=r"serial\.port: missing"):
        make_tool({"type": "serial"})


def test_commands_need_a_connection() -> None:
    tool = SerialTool(SerialToolConfig(port="loop://"))
    with pytest.raises(ToolNotConnectedError, match=r"Run \.connect\(\) first\."):
        tool.enable()
    tool.disable()  # never raises when off
