"""Small reachable paths for the robot tests (tool pointing down in front of the robot)."""

from __future__ import annotations

import numpy as np

from app.planning.toolpath import Toolpath
from app.robots.ur5e import UR5eKinematics

HOME_Q = np.array([0.0, -1.5708, 1.5708, -1.5708, -1.5708, 0.0])
TCP_OFFSET = (0.0, 0.0, 0.15, 0.0, 0.0, 0.0)
KIN = UR5eKinematics(tcp_offset=TCP_OFFSET)
HOME_POSE = KIN.fk_pose(HOME_Q)


def line_path(
    n: int = 50,
    length_m: float = 0.098,
    speed: float = 0.05,
    accel: float = 0.5,
    blend: float = 0.0009,
    start: np.ndarray | None = None,
    drop_m: float = 0.02,
) -> Toolpath:
    """A straight seam along +y, ``drop_m`` below ``start`` (default: the home TCP)."""
    p0 = HOME_POSE if start is None else np.asarray(start, dtype=np.float64)
    poses = np.tile(p0, (n, 1))
    poses[:, 1] += np.linspace(0.0, length_m, n)
    poses[:, 2] -= drop_m
    radii = np.full(n, blend)
    radii[0] = radii[-1] = 0.0  # UR stops at the first and last waypoint (Toolpath)
    return Toolpath(poses, speed, accel, radii, True, 0)
