"""The one table of robot backends and ``make_robot`` (re-exported by ``app.robots``)."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, Any

from pydantic import TypeAdapter

from app.config import validate_config
from app.robots.config import RobotConfig, SimRobotConfig, URRTDERobotConfig

if TYPE_CHECKING:
    from app.robots.robot import Robot


def _load_sim(config: Any) -> Robot:
    from app.robots.sim import SimRobot

    return SimRobot(config)


def _load_ur_rtde(config: Any) -> Robot:
    from app.robots.ur_rtde_backend import URRTDERobot

    return URRTDERobot(config)


# type -> loader. The one place a backend is chosen.
ROBOT_BACKENDS: dict[str, Callable[[Any], Robot]] = {
    "sim": _load_sim,
    "ur_rtde": _load_ur_rtde,
}

_ADAPTER: TypeAdapter[SimRobotConfig | URRTDERobotConfig] = TypeAdapter(RobotConfig)


class _RobotSection:
    """Validates a bare mapping as a robot config (for messages naming the key)."""

    @staticmethod
    def model_validate(data: Any) -> SimRobotConfig | URRTDERobotConfig:
        return _ADAPTER.validate_python(data)


def make_robot(
    config: SimRobotConfig | URRTDERobotConfig | Mapping[str, Any], source: str = "robot"
) -> Robot:
    """A robot (not yet connected) for a config object or a mapping with ``type:``.

    A bad mapping raises InputError naming ``source`` and the key."""
    if isinstance(config, Mapping):
        checked: Any = validate_config(dict(config), _RobotSection, source)  # type: ignore[type-var]
        cfg: SimRobotConfig | URRTDERobotConfig = checked
    else:
        cfg = config
    return ROBOT_BACKENDS[cfg.type](cfg)
