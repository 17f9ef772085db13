"""The simulated cleaning tool of the sim station: same interface and faults, no hardware.

It keeps the state a real controller would report (running, speed) and can be given a fault
(``inject_fault``) so the cycle's fault handling is tested without a serial line. The sim robot
reads ``running`` for its executed-trajectory log, so flash is removed only where the tool
actually ran.
"""

from __future__ import annotations

from app.tools.config import SimToolConfig
from app.tools.tool import Tool, ToolError, ToolFaultError, ToolStatus


class SimTool(Tool):
    name = "sim tool"

    def __init__(self, config: SimToolConfig | None = None) -> None:
        self.config = config or SimToolConfig()
        self._connected = False
        self._running = False
        self._speed = 0.0
        self._set_speed = self.config.speed_rpm
        self._fault: str | None = None
        self._fault_on_enable: str | None = None
        # (command, argument) in order, for tests and the run record.
        self.log: list[tuple[str, float]] = []

    @property
    def is_connected(self) -> bool:
        return self._connected

    @property
    def running(self) -> bool:
        return self._running

    def connect(self) -> None:
        self._connected = True
        self.disable()

    def disconnect(self) -> None:
        if self._connected:
            self.disable()
        self._connected = False

    def inject_fault(self, text: str = "3 overtemp", *, on_enable: bool = False) -> None:
        """Latch a fault now (the tool stops), or at the next enable()."""
        if on_enable:
            self._fault_on_enable = text
        else:
            self._fault = text
            self._running, self._speed = False, 0.0

    def clear_fault(self) -> None:
        self._fault = None

    def set_speed(self, rpm: float) -> None:
        self._require_connected()
        if not 0 <= rpm <= self.config.max_speed_rpm:
            raise ToolError(
                f"{self.name}: speed {rpm} rpm outside [0, {self.config.max_speed_rpm}] rpm"
            )
        if self._fault:
            raise ToolFaultError(f"{self.name}: fault {self._fault} (to 'SPD {round(rpm)}')")
        self._set_speed = float(rpm)
        if self._running:
            self._speed = self._set_speed
        self.log.append(("speed", float(rpm)))

    def enable(self) -> None:
        self._require_connected()
        if self._fault_on_enable:
            self._fault, self._fault_on_enable = self._fault_on_enable, None
        if self._fault:
            self._running, self._speed = False, 0.0
            raise ToolFaultError(f"{self.name}: fault {self._fault} (to 'EN 1')")
        self.set_speed(self.config.speed_rpm)
        self._running, self._speed = True, self._set_speed
        self.log.append(("enable", self._speed))

    def disable(self) -> None:
        self._running, self._speed = False, 0.0
        if self._connected:
            self.log.append(("disable", 0.0))

    def status(self) -> ToolStatus:
        self._require_connected()
        if self._fault:
            raise ToolFaultError(f"{self.name}: fault {self._fault}")
        return ToolStatus(self._running, self._speed, None)
