"""Config objects for the robot backends, chosen by ``type:`` in the station YAML.

```yaml
robot:
  type: ur_rtde          # or: sim
  host: 192.168.1.10
  tcp_offset: [0, 0, 0.145, 0, 0, 0]
  limits: {max_tcp_speed_m_s: 0.25}
```

Every field has a unit in its name or its docstring; unknown keys are errors (``Config``).
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

from pydantic import Field, model_validator

from app.config import Config

Vec3 = tuple[float, float, float]
Pose6 = tuple[float, float, float, float, float, float]


class WorkspaceBox(Config):
    """Axis-aligned box in the robot base frame that every TCP waypoint must lie in (m).

    The table is z = 0, so ``min_m[2]`` > 0 keeps the tool off the table top."""

    min_m: Vec3 = (-0.85, -0.85, 0.005)
    max_m: Vec3 = (0.85, 0.85, 1.1)

    @model_validator(mode="after")
    def _ordered(self) -> WorkspaceBox:
        if any(lo >= hi for lo, hi in zip(self.min_m, self.max_m, strict=True)):
            raise ValueError(
                f"min_m must be below max_m on every axis, got {self.min_m}/{self.max_m}"
            )
        return self


class RobotLimits(Config):
    """Limits every command is checked against before anything is sent (validation.py)."""

    # UR5e joint speed limit is pi rad/s on every joint (datasheet).
    max_joint_speed_rad_s: float = Field(math.pi, gt=0, le=math.pi)
    max_joint_accel_rad_s2: float = Field(8.0, gt=0)
    # Cleaning runs slowly; the controller allows far more, this is the station's own bound.
    max_tcp_speed_m_s: float = Field(0.5, gt=0, le=1.0)
    max_tcp_accel_m_s2: float = Field(2.5, gt=0)
    # Largest change of any joint between consecutive waypoints: a bigger one means the IK
    # branch flipped or the path passes near a singularity, and a moveL would whip the arm.
    max_joint_jump_rad: float = Field(0.5, gt=0)
    # |sin q5| below this is a wrist singularity: q4 and q6 align and their speeds blow up.
    wrist_singularity_margin: float = Field(0.08, ge=0, lt=1)
    # |sin q3| below this: arm fully stretched or folded (elbow singularity).
    elbow_singularity_margin: float = Field(0.05, ge=0, lt=1)
    # Wrist centre closer than this to the shoulder singular cylinder (radius d4) (m).
    shoulder_singularity_margin_m: float = Field(0.03, ge=0)
    # Segments longer than this are checked at intermediate points too, because a straight
    # TCP line between two good waypoints can still pass a singularity or leave the box (m).
    segment_check_step_m: float = Field(0.02, gt=0)
    workspace: WorkspaceBox = WorkspaceBox()


class _RobotCommon(Config):
    # flange_from_tcp as a UR pose [x, y, z, rx, ry, rz] (m, rad): the tool's tip.
    tcp_offset: Pose6 = (0.0, 0.0, 0.15, 0.0, 0.0, 0.0)
    payload_kg: float = Field(1.2, ge=0, le=5.0)
    payload_cog_m: Vec3 = (0.0, 0.0, 0.06)
    limits: RobotLimits = RobotLimits()
    # Joint configuration the station parks in; the first IK choice is made near it.
    home_q: Pose6 = (0.0, -1.5708, 1.5708, -1.5708, -1.5708, 0.0)


class SimRobotConfig(_RobotCommon):
    """The simulated UR5e (``type: sim``): same validation, timed motion, trajectory log."""

    type: Literal["sim"] = "sim"
    # Executed-trajectory samples are at most this far apart in space and time.
    sample_step_m: float = Field(0.001, gt=0)
    sample_period_s: float = Field(0.008, gt=0)
    # 0: motions complete instantly in wall time (virtual clock); 1: real time; 0.1: 10x fast.
    realtime_factor: float = Field(0.0, ge=0)


class URRTDERobotConfig(_RobotCommon):
    """A real UR controller over ur_rtde (``type: ur_rtde``).

    ur_rtde always uses the controller's fixed ports (RTDE 30004, script 30003, dashboard
    29999); only the dashboard port is ours to choose because that client is written here."""

    type: Literal["ur_rtde"] = "ur_rtde"
    host: str = Field(min_length=1)
    dashboard_port: int = Field(29999, ge=1, le=65535)
    # -1: ur_rtde picks 500 Hz for e-Series, 125 Hz for CB3.
    rtde_frequency_hz: float = -1.0
    # A refused TCP connect is retried this many times (a controller that is still booting);
    # 0 fails at once. Motion itself is never retried.
    connect_retries: int = Field(0, ge=0, le=10)
    retry_delay_s: float = Field(1.0, ge=0, le=30)
    # Start the ur_rtde driver process when the robot object is made, so connect() does not
    # wait for an interpreter and ur_rtde to load (~0.2-1 s on a busy station PC).
    prestart_driver: bool = True
    # Socket timeout of the dashboard client (s).
    dashboard_timeout_s: float = Field(2.0, gt=0)


RobotConfig = Annotated[SimRobotConfig | URRTDERobotConfig, Field(discriminator="type")]
