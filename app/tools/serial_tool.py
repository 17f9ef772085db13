"""The cleaning tool over a serial line (pyserial): a small ASCII line protocol.

Protocol (host = station, device = tool controller), 8N1, any baud rate:

- Every message is one line of printable ASCII ending in ``\\n`` (a preceding ``\\r`` is
  ignored). The device answers every command with exactly one line, within the timeout.
- Optional checksum: a line may end in ``*HH``, the XOR of all bytes before ``*`` as two
  upper-case hex digits (NMEA style). With ``checksum: true`` the host appends it and
  requires it on every answer; a wrong checksum is a protocol error.

=================  ==============================  =========================================
host sends         device answers                  meaning
=================  ==============================  =========================================
``ID?``            ``ID <model> <firmware>``       identify (sent on connect)
``EN 1``           ``OK``                          start the spindle / arm the actuator
``EN 0``           ``OK``                          stop
``SPD <rpm>``      ``OK``                          set speed, integer rpm
``STAT?``          ``STAT <RUN|STOP> <rpm> OK``    state, measured speed, no fault
                   ``STAT <RUN|STOP> <rpm> FLT <code> <text>``  a latched fault
``CLR``            ``OK``                          clear a latched fault (operator action)
=================  ==============================  =========================================

Any command may instead be answered ``FLT <code> <text>`` (the device refuses it because a
fault is latched: the host raises ToolFaultError) or ``ERR <text>`` (malformed command:
ToolProtocolError). ``EN 0`` is always accepted, even with a fault latched, so the tool can
always be switched off.
"""

from __future__ import annotations

import contextlib
import threading
import time
from typing import Any

from app.tools.config import SerialToolConfig
from app.tools.tool import (
    SerialPortNotFoundError,
    Tool,
    ToolError,
    ToolFaultError,
    ToolProtocolError,
    ToolStatus,
    ToolTimeoutError,
)


def checksum(body: str) -> str:
    """Two hex digits: XOR of the bytes of ``body``."""
    value = 0
    for b in body.encode("ascii"):
        value ^= b
    return f"{value:02X}"


def frame(body: str, with_checksum: bool) -> bytes:
    return (f"{body}*{checksum(body)}" if with_checksum else body).encode("ascii") + b"\n"


def unframe(line: bytes, require_checksum: bool) -> str:
    """Strip the line ending and check / strip an optional checksum."""
    text = line.decode("ascii", errors="replace").rstrip("\r\n")
    if "*" in text:
        body, _, given = text.rpartition("*")
        if given.upper() != checksum(body):
            raise ToolProtocolError(f"tool answer {text!r}: checksum {given} != {checksum(body)}")
        return body
    if require_checksum:
        raise ToolProtocolError(f"tool answer {text!r}: checksum missing")
    return text


def parse_status(body: str) -> ToolStatus:
    """``STAT RUN 12000 OK`` / ``STAT STOP 0 FLT 3 overtemp`` -> ToolStatus."""
    parts = body.split()
    if len(parts) < 4 or parts[0] != "STAT" or parts[1] not in ("RUN", "STOP"):
        raise ToolProtocolError(f"tool status {body!r}: expected 'STAT RUN|STOP <rpm> OK|FLT ...'")
    try:
        rpm = float(parts[2])
    except ValueError:
        raise ToolProtocolError(
            f"tool status {body!r}: speed {parts[2]!r} is not a number"
        ) from None
    if parts[3] == "OK":
        return ToolStatus(parts[1] == "RUN", rpm, None)
    if parts[3] == "FLT":
        return ToolStatus(parts[1] == "RUN", rpm, " ".join(parts[4:]) or "unspecified")
    raise ToolProtocolError(f"tool status {body!r}: expected OK or FLT after the speed")


class SerialTool(Tool):
    """A spindle / knife controller on a serial port or any pyserial URL."""

    def __init__(self, config: SerialToolConfig) -> None:
        self.config = config
        self.name = f"tool on {config.port}"
        self._serial: Any = None  # serial.Serial once connected
        self._lock = threading.Lock()
        self._running = False
        self.identity = ""

    @property
    def is_connected(self) -> bool:
        return self._serial is not None

    @property
    def running(self) -> bool:
        return self._running

    def connect(self) -> None:
        if self._serial is not None:
            return
        import serial  # pyserial

        try:
            self._serial = serial.serial_for_url(
                self.config.port, baudrate=self.config.baudrate, timeout=self.config.timeout_s
            )
        except serial.SerialException as exc:
            if "No such file" in str(exc) or "could not open port" in str(exc):
                raise SerialPortNotFoundError(
                    f"tool.port: serial port {self.config.port!r} not found ({exc})"
                ) from None
            raise ToolError(f"{self.name}: cannot open ({exc})") from None
        self._serial.reset_input_buffer()
        answer = self.command("ID?")
        if not answer.startswith("ID "):
            self.disconnect()
            raise ToolProtocolError(
                f"{self.name}: expected 'ID <model> <firmware>' to ID?, got {answer!r}"
            )
        self.identity = answer[3:]
        self.disable()  # a tool left running by a crashed run is stopped first

    def disconnect(self) -> None:
        if self._serial is None:
            return
        try:
            self.disable()
        except ToolError:
            pass  # closing anyway; the device's own watchdog is the last line
        finally:
            self._serial.close()
            self._serial = None

    def command(self, body: str) -> str:
        """Send one command and return the answer body; FLT -> ToolFaultError, ERR ->
        ToolProtocolError, silence -> ToolTimeoutError."""
        self._require_connected()
        assert self._serial is not None
        with self._lock:
            self._serial.write(frame(body, self.config.checksum))
            self._serial.flush()
            deadline = time.monotonic() + self.config.timeout_s
            line = b""
            while not line.endswith(b"\n"):
                left = deadline - time.monotonic()
                if left <= 0:
                    raise ToolTimeoutError(
                        f"{self.name}: no answer to {body!r} within {self.config.timeout_s} s"
                    )
                self._serial.timeout = left
                chunk = self._serial.readline()
                if not chunk:
                    continue
                line += chunk
        answer = unframe(line, self.config.checksum)
        if answer.startswith("FLT"):
            self._running = False if body == "EN 0" else self._running
            raise ToolFaultError(
                f"{self.name}: fault {answer[3:].strip() or 'unspecified'} (to {body!r})"
            )
        if answer.startswith("ERR"):
            raise ToolProtocolError(f"{self.name}: {body!r} rejected: {answer[3:].strip()}")
        return answer

    def _ok(self, body: str) -> None:
        answer = self.command(body)
        if answer != "OK":
            raise ToolProtocolError(f"{self.name}: expected OK to {body!r}, got {answer!r}")

    def set_speed(self, rpm: float) -> None:
        if not 0 <= rpm <= self.config.max_speed_rpm:
            raise ToolError(
                f"{self.name}: speed {rpm} rpm outside [0, {self.config.max_speed_rpm}] rpm"
            )
        self._ok(f"SPD {round(rpm)}")

    def enable(self) -> None:
        try:
            self.set_speed(self.config.speed_rpm)
            self._ok("EN 1")
            self._running = True
            deadline = time.monotonic() + self.config.spin_up_timeout_s
            while True:
                st = self.status()  # raises ToolFaultError on a latched fault
                if st.running and st.speed_rpm >= 0.9 * self.config.speed_rpm:
                    return
                if time.monotonic() > deadline:
                    raise ToolFaultError(
                        f"{self.name}: not at speed {self.config.speed_rpm:.0f} rpm within "
                        f"{self.config.spin_up_timeout_s} s (measured {st.speed_rpm:.0f} rpm)"
                    )
                time.sleep(0.02)
        except ToolError:
            with contextlib.suppress(ToolError):
                self.disable()
            raise

    def disable(self) -> None:
        if self._serial is None:
            self._running = False
            return
        try:
            self._ok("EN 0")
        finally:
            self._running = False

    def status(self) -> ToolStatus:
        st = parse_status(self.command("STAT?"))
        self._running = st.running
        if st.fault:
            raise ToolFaultError(f"{self.name}: fault {st.fault}")
        return st

    def clear_fault(self) -> None:
        """Operator action after the cause was fixed."""
        self._ok("CLR")
