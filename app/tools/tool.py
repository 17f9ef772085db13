"""The cleaning-tool interface (spindle or knife actuator) every backend implements.

The cycle calls ``enable()`` before a pass, ``disable()`` after it and on every fault, and
``status()`` to check the tool is really running. A fault reported by the tool raises
``ToolFaultError`` so the cycle stops; a tool that does not answer raises ``ToolTimeoutError``.
``disable()`` is the one call that must work in an error path: it never raises for a tool
that is already off.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass

from app.device import Connectable
from app.errors import DeviceError, InputError


class ToolError(DeviceError):
    """Any failure of the cleaning tool."""


class ToolFaultError(ToolError):
    """The tool reports a fault (over-temperature, stall, ...): stop the cycle."""


class ToolTimeoutError(ToolError):
    """The tool did not answer in time."""


class ToolProtocolError(ToolError):
    """An answer that is not in the protocol (bad checksum, unknown reply)."""


class ToolNotConnectedError(ToolError):
    """A command was given to a tool that is not connected."""


class SerialPortNotFoundError(InputError, ToolError):
    """The configured serial port does not exist: a configuration error (exit code 2)."""


@dataclass(frozen=True)
class ToolStatus:
    """running: the spindle turns / the knife actuator is active; speed_rpm: the measured
    speed; fault: None, or the tool's fault text (``"3 overtemp"``)."""

    running: bool
    speed_rpm: float
    fault: str | None = None


class Tool(Connectable):
    name = "tool"

    @property
    @abc.abstractmethod
    def is_connected(self) -> bool: ...

    @abc.abstractmethod
    def connect(self) -> None: ...

    @abc.abstractmethod
    def disconnect(self) -> None:
        """Switch the tool off (best effort) and close; safe to call twice."""

    @abc.abstractmethod
    def enable(self) -> None:
        """Start the tool at the set speed; raises ToolFaultError if it reports a fault."""

    @abc.abstractmethod
    def disable(self) -> None:
        """Stop the tool. Never raises for a tool that is already off."""

    @abc.abstractmethod
    def set_speed(self, rpm: float) -> None: ...

    @abc.abstractmethod
    def status(self) -> ToolStatus: ...

    @property
    def running(self) -> bool:
        """Last known running state (no I/O); the sim robot logs it with each sample."""
        return False

    def _require_connected(self) -> None:
        if not self.is_connected:
            raise ToolNotConnectedError(f"{self.name} is not connected. Run .connect() first.")
