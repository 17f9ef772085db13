"""The robot layer: one ``Robot`` interface, ``sim`` and ``ur_rtde`` backends.

Backends are chosen by the config's ``type:`` through the one explicit table
``ROBOT_BACKENDS`` (no registration by import side effect)::

    from app.robots import make_robot
    robot = make_robot({"type": "sim"})          # or a SimRobotConfig / URRTDERobotConfig
    with robot:
        robot.move_path(toolpath)
"""

from __future__ import annotations

from typing import Any

# Imported lazily so that a child process that only needs ``app.robots.ur_rtde_driver``
# (stdlib + ur_rtde) does not pay for pydantic, numpy and scipy at start-up.
_EXPORTS = {"ROBOT_BACKENDS", "RobotConfig", "SimRobotConfig", "URRTDERobotConfig", "make_robot"}


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        from app.robots import backends

        return getattr(backends, name)
    raise AttributeError(f"module 'app.robots' has no attribute {name!r}")


__all__ = sorted(_EXPORTS)
