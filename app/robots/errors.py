"""Typed robot errors. Every ``False`` from ur_rtde and every fault of the simulator becomes one
of these, so the cycle can stop, switch the tool off and say what happened in one line.

All are ``app.errors.DeviceError``; none of them is ever answered by retrying the motion.
"""

from __future__ import annotations

from app.errors import DeviceError


class DeviceNotConnectedError(DeviceError):
    """A command was given to a robot or tool that is not connected."""


class ProtectiveStopError(DeviceError):
    """The controller is in a protective stop. Motion stays locked until an operator has
    checked the cell and called ``unlock_protective_stop()``."""


class EmergencyStopError(DeviceError):
    """An emergency stop is active (pendant, cell or system e-stop)."""


class ControlScriptError(DeviceError):
    """The control script on the controller did not start, stopped, or refused a command."""


class ConnectionLostError(DeviceError):
    """The connection to the controller failed or dropped."""
