"""After a move returns, state() shows where it ended, not the receive stream's older packets."""

from __future__ import annotations

from typing import Any

import numpy as np

from app.robots.config import URRTDERobotConfig
from app.robots.ur_rtde_backend import URRTDERobot
from tests.app.robots.paths import HOME_Q

TARGET = HOME_Q + np.array([0.2, 0, 0, 0, 0, 0])


class _Driver:
    """The driver process's answers: the move returns, then the receive stream still holds one
    packet from before the end (timestamp 1.0, read twice), then the packets after it."""

    def __init__(self) -> None:
        self.stream: list[tuple[float, np.ndarray]] = [(0.0, HOME_Q.copy())]

    def poll(self) -> None:  # stands in for the driver's Popen: still running
        return None

    def call(self, method: str, deadline_s: float, **kwargs: Any) -> Any:
        if method == "move_j":
            before = HOME_Q + np.array([0.192, 0, 0, 0, 0, 0])
            self.stream = [(1.0, before), (1.0, before), (1.004, TARGET), (1.008, TARGET)]
            return True
        assert method == "state", method
        t, q = self.stream.pop(0) if len(self.stream) > 1 else self.stream[0]  # the last repeats
        return {
            "q": q.tolist(),
            "tcp_pose": [0.0] * 6,
            "safety_status_bits": 0,
            "emergency_stop": False,
            "protective_stop": False,
            "program_running": True,
            "timestamp": t,
        }


def test_state_after_a_move_is_where_it_ended() -> None:
    robot = URRTDERobot(URRTDERobotConfig(host="127.0.0.1"))
    driver = _Driver()
    robot._proc = driver  # type: ignore[assignment]
    robot._call = driver.call  # type: ignore[method-assign]
    robot.move_joints(TARGET, speed=1.0, accel=1.0)
    assert np.allclose(robot.state().q, TARGET, atol=1e-12)
