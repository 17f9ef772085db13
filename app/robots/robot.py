"""The ``Robot`` interface every backend implements (sim, ur_rtde).

The public methods here hold the rules that must not differ between backends:

- a guard: any command on a disconnected robot raises ``DeviceNotConnectedError`` saying
  ``Run .connect() first.``;
- validation (``app.robots.validation``) of the *whole* command before the backend is asked to
  send anything: an invalid path raises ``SafetyError`` and sends nothing;
- no motion while a protective or emergency stop is active; a protective stop is cleared only by
  ``unlock_protective_stop()``, an explicit operator action; motion is never retried here.

Backends implement the ``_``-prefixed methods and raise the typed errors of
``app.robots.errors`` for every failure of the controller.

Example::

    with make_robot(SimRobotConfig()) as robot:
        report = robot.move_path(toolpath)   # validated, then executed
        print(robot.state().tcp_pose)
"""

from __future__ import annotations

import abc
import enum
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from app.device import Connectable
from app.errors import SafetyError
from app.planning.toolpath import Toolpath
from app.robots.config import RobotLimits
from app.robots.errors import DeviceNotConnectedError, EmergencyStopError, ProtectiveStopError
from app.robots.ur5e import UR5eKinematics
from app.robots.validation import (
    ValidationReport,
    validate_joint_move,
    validate_toolpath,
)

Array = NDArray[np.float64]


def single_move(pose: ArrayLike, speed: float, accel: float) -> Toolpath:
    """A one-waypoint Toolpath: a plain moveL, validated like any path."""
    return Toolpath(
        np.asarray(pose, dtype=np.float64).reshape(1, 6),
        np.array([speed], dtype=np.float64),
        np.array([accel], dtype=np.float64),
        np.zeros(1),
        np.zeros(1, dtype=np.bool_),
        np.full(1, -1, dtype=np.int64),
    )


class SafetyState(enum.StrEnum):
    NORMAL = "normal"
    PROTECTIVE_STOP = "protective_stop"
    EMERGENCY_STOP = "emergency_stop"


@dataclass(frozen=True)
class RobotState:
    """A snapshot of the arm. q (6,) rad; tcp_pose (6,) UR pose in the base frame;
    base_from_flange 4x4 (m); program_running: the control script is running."""

    q: Array
    tcp_pose: Array
    base_from_flange: Array
    safety: SafetyState
    program_running: bool
    time_s: float


class Robot(Connectable):
    """A UR5e-class arm. Use as a context manager or call connect()/disconnect()."""

    name = "robot"

    def __init__(self, kinematics: UR5eKinematics, limits: RobotLimits) -> None:
        self.kinematics = kinematics
        self.limits = limits
        self.last_report: ValidationReport | None = None

    # ------------------------------------------------------------- lifecycle
    @property
    @abc.abstractmethod
    def is_connected(self) -> bool: ...

    @abc.abstractmethod
    def connect(self) -> None:
        """Open the connection; raises ConnectionLostError / ControlScriptError on failure."""

    @abc.abstractmethod
    def disconnect(self) -> None:
        """Close the connection; safe to call twice."""

    def _require_connected(self) -> None:
        if not self.is_connected:
            raise DeviceNotConnectedError(f"{self.name} is not connected. Run .connect() first.")

    # ----------------------------------------------------------------- state
    def state(self) -> RobotState:
        self._require_connected()
        return self._state()

    def _require_motion_allowed(self) -> RobotState:
        st = self.state()
        if st.safety is SafetyState.EMERGENCY_STOP:
            raise EmergencyStopError(
                f"{self.name}: emergency stop is active; release it on the cell, then reconnect"
            )
        if st.safety is SafetyState.PROTECTIVE_STOP:
            raise ProtectiveStopError(
                f"{self.name}: protective stop is active; check the cell, then call unlock_protective_stop()"
            )
        return st

    # ---------------------------------------------------------------- motion
    def move_joints(self, q: ArrayLike, speed: float = 1.0, accel: float = 1.4) -> ValidationReport:
        """moveJ to q (rad) at joint speed (rad/s) and acceleration (rad/s^2)."""
        st = self._require_motion_allowed()
        report = validate_joint_move(q, self.kinematics, self.limits, st.q, speed, accel)
        self.last_report = report
        if not report.ok:
            raise SafetyError(f"moveJ rejected, nothing sent: {report.summary()}")
        self._move_joints(np.asarray(q, dtype=np.float64).reshape(6), float(speed), float(accel))
        return report

    def move_linear(
        self, pose: ArrayLike, speed: float = 0.1, accel: float = 0.5
    ) -> ValidationReport:
        """moveL of the TCP to a UR pose (m, rad) at TCP speed (m/s) and acceleration (m/s^2)."""
        p = np.asarray(pose, dtype=np.float64).reshape(-1)
        if p.shape != (6,):
            raise SafetyError(
                f"moveL rejected, nothing sent: pose must have 6 values, got {p.shape[0]}"
            )
        path = single_move(p, speed, accel)
        st = self._require_motion_allowed()
        report = validate_toolpath(path, self.kinematics, self.limits, st.q)
        self.last_report = report
        if not report.ok:
            raise SafetyError(f"moveL rejected, nothing sent: {report.summary()}")
        self._move_linear(p, float(speed), float(accel), report)
        return report

    def validate(self, toolpath: Toolpath, q_start: ArrayLike | None = None) -> ValidationReport:
        """Validate without moving; q_start defaults to the current configuration."""
        q0 = self.state().q if q_start is None else np.asarray(q_start, dtype=np.float64)
        return validate_toolpath(toolpath, self.kinematics, self.limits, q0)

    def move_path(self, toolpath: Toolpath) -> ValidationReport:
        """Validate the whole blended path from the current configuration, then run it as one
        motion. A path that fails validation raises SafetyError and sends nothing."""
        st = self._require_motion_allowed()
        report = validate_toolpath(toolpath, self.kinematics, self.limits, st.q)
        self.last_report = report
        if not report.ok:
            raise SafetyError(f"path rejected, nothing sent: {report.summary()}")
        self._move_path(toolpath, report)
        return report

    def stop(self, decel: float = 2.0) -> None:
        """Stop any motion (m/s^2 for the TCP). Never raises for a robot already stopped."""
        self._require_connected()
        self._stop(decel)

    def unlock_protective_stop(self) -> None:
        """Operator action: clear a protective stop after the cell was checked."""
        self._require_connected()
        self._unlock_protective_stop()

    # --------------------------------------------------------- backend hooks
    @abc.abstractmethod
    def _state(self) -> RobotState: ...

    @abc.abstractmethod
    def _move_joints(self, q: Array, speed: float, accel: float) -> None: ...

    @abc.abstractmethod
    def _move_linear(
        self, pose: Array, speed: float, accel: float, report: ValidationReport
    ) -> None: ...

    @abc.abstractmethod
    def _move_path(self, toolpath: Toolpath, report: ValidationReport) -> None: ...

    @abc.abstractmethod
    def _stop(self, decel: float) -> None: ...

    @abc.abstractmethod
    def _unlock_protective_stop(self) -> None: ...


def make_robot(config: Any, source: str = "robot") -> Robot:
    """Same as ``app.robots.make_robot`` (kept here for callers that import it from this
    module); the backend table lives in ``app.robots.backends``."""
    from app.robots.backends import make_robot as _make

    return _make(config, source)
