"""The real ur_rtde 1.6.5 client, through our backend, against the loopback UR emulator.

Done-when figures (issue 5): connects; a 50-waypoint blended path runs; a protective stop
mid-path raises ProtectiveStopError, the tool goes off within 1 s and nothing moves after;
a control script that never starts is a clear error within 6 s; no server is an error at once.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest

from app.errors import SafetyError
from app.planning.toolpath import Toolpath
from app.robots import make_robot
from app.robots.config import URRTDERobotConfig
from app.robots.errors import (
    ConnectionLostError,
    ControlScriptError,
    EmergencyStopError,
    ProtectiveStopError,
)
from app.robots.robot import SafetyState
from app.robots.ur_rtde_backend import URRTDERobot
from app.tools.config import SerialToolConfig
from app.tools.serial_tool import SerialTool
from tests.app.robots.paths import HOME_Q, TCP_OFFSET, line_path
from tests.support.fake_tool import FakeToolDevice

pytestmark = pytest.mark.timeout(60)
CFG = URRTDERobotConfig(host="127.0.0.1", tcp_offset=TCP_OFFSET)


def _robot() -> URRTDERobot:
    robot = make_robot(CFG)
    assert isinstance(robot, URRTDERobot)
    return robot


@pytest.fixture
def robot(emulator: Any) -> Iterator[URRTDERobot]:
    emulator.clear_faults()
    emulator.set_q(HOME_Q.tolist())
    r = _robot()
    r.connect()
    emulator.clear_log()
    try:
        yield r
    finally:
        r.disconnect()
        emulator.clear_faults()


def test_no_server_is_a_clear_error_at_once() -> None:
    # 127.0.0.2 is loopback too, and nothing listens there (the emulator binds 127.0.0.1 only),
    # so this test needs neither the emulator lock nor free ports.
    robot = URRTDERobot(CFG.model_copy(update={"host": "127.0.0.2"}))
    t0 = time.perf_counter()
    with pytest.raises(ConnectionLostError, match=r"no UR controller at 127\.0\.0\.2:30004"):
        robot.connect()
    assert time.perf_counter() - t0 < 0.5
    assert not robot.is_connected
    # bounded retries for a controller that is still booting: 1 + 2 tries, then the error
    patient = URRTDERobot(
        CFG.model_copy(update={"host": "127.0.0.2", "connect_retries": 2, "retry_delay_s": 0.1})
    )
    t0 = time.perf_counter()
    with pytest.raises(ConnectionLostError, match="no UR controller"):
        patient.connect()
    assert 0.2 <= time.perf_counter() - t0 < 1.0


def test_connects_and_reads_state(emulator: Any) -> None:
    emulator.set_q(HOME_Q.tolist())
    robot = _robot()
    t0 = time.perf_counter()
    robot.connect()
    try:
        assert time.perf_counter() - t0 < 3.0
        st = robot.state()
        assert np.allclose(st.q, HOME_Q)
        assert st.safety is SafetyState.NORMAL and st.program_running
        # setTcp reached the controller: its TCP pose matches our kinematics with the offset
        assert np.allclose(emulator.snapshot()["tcp_offset"], TCP_OFFSET)
        assert np.allclose(st.tcp_pose[:3], robot.kinematics.fk_pose(st.q)[:3], atol=1e-6)
    finally:
        robot.disconnect()
    assert not robot.is_connected


def test_50_waypoint_blended_path_runs(robot: URRTDERobot, emulator: Any) -> None:
    tp = line_path(n=50, speed=0.1)
    robot.move_path(tp)
    snap = emulator.snapshot()
    rows = np.asarray(snap["path"])
    assert rows.shape == (50, 9)
    assert np.allclose(rows[:, :6], tp.poses, atol=2e-6)  # ur_rtde writes 6 significant digits
    assert np.allclose(rows[:, 6], 0.1) and np.allclose(rows[:, 7], 0.5)
    assert np.allclose(rows[:, 8], tp.blend_radii, atol=1e-9)
    assert [c for _, c in snap["commands"]][-1] == 45  # MOVE_PATH
    assert np.allclose(robot.state().tcp_pose[:3], tp.positions[-1], atol=1e-5)


def test_move_joints_and_linear(robot: URRTDERobot, emulator: Any) -> None:
    target = HOME_Q + np.array([0.2, 0, 0, 0, 0, 0])
    robot.move_joints(target, speed=1.0, accel=1.0)
    assert np.allclose(robot.state().q, target, atol=1e-6)
    goal = robot.state().tcp_pose.copy()
    goal[2] -= 0.03
    robot.move_linear(goal, speed=0.1, accel=0.5)
    assert np.allclose(robot.state().tcp_pose[:3], goal[:3], atol=1e-5)
    cmds = [c for _, c in emulator.snapshot()["commands"]]
    assert cmds[-2:] == [1, 3]


def test_invalid_path_sends_nothing(robot: URRTDERobot, emulator: Any) -> None:
    tp = line_path(n=50)
    speeds = tp.speeds.copy()
    speeds[17] = 3.0
    bad = Toolpath(tp.poses, speeds, tp.accelerations, tp.blend_radii, tp.tool_on, tp.pass_index)
    with pytest.raises(SafetyError, match=r"waypoint 17: TCP speed 3 m/s > 0.5 m/s"):
        robot.move_path(bad)
    snap = emulator.snapshot()
    assert snap["commands"] == [] and snap["scripts"] == [] and snap["motion"] == []


def test_protective_stop_mid_path_stops_everything_within_1s(
    robot: URRTDERobot, emulator: Any
) -> None:
    with FakeToolDevice() as device:
        tool = SerialTool(SerialToolConfig(port=device.port))
        tool.connect()
        tool.enable()
        assert device.enabled
        emulator.set_fault(protective_stop_after_s=0.15)
        t_raised = t_off = None
        with pytest.raises(ProtectiveStopError, match="unlock_protective_stop"):
            try:
                robot.move_path(line_path(n=50, speed=0.1))
            except ProtectiveStopError:
                t_raised = time.monotonic()
                tool.disable()  # what the cycle does on any fault
                t_off = time.monotonic()
                raise
        assert not device.enabled and device.received[-1] == "EN 0"
        tool.disconnect()
    snap = emulator.snapshot()
    t_stop = next(t for t, what in snap["events"] if what == "protective stop")
    assert t_raised is not None and t_off is not None
    assert t_raised - t_stop < 1.0 and t_off - t_stop < 1.0
    assert all(t <= t_stop for t, _ in snap["motion"]), "the arm moved after the stop"
    assert all(t <= t_stop for t, _ in snap["commands"]), "a command was sent after the stop"
    # locked: no motion is even sent until the operator unlocks
    with pytest.raises(ProtectiveStopError):
        robot.move_joints(HOME_Q)
    assert len(emulator.snapshot()["commands"]) == len(snap["commands"])
    robot.unlock_protective_stop()
    assert robot.state().safety is SafetyState.NORMAL
    robot.move_joints(HOME_Q, speed=1.0, accel=1.0)
    assert np.allclose(robot.state().q, HOME_Q, atol=1e-6)


def test_emergency_stop_is_typed(robot: URRTDERobot, emulator: Any) -> None:
    emulator.set_fault(emergency_stop_after_s=0.1)
    with pytest.raises(EmergencyStopError):
        robot.move_path(line_path(n=50, speed=0.1))
    assert robot.state().safety is SafetyState.EMERGENCY_STOP


def test_dropped_connection_is_typed_and_not_retried(robot: URRTDERobot, emulator: Any) -> None:
    emulator.set_fault(drop_connection_after_s=0.1)
    t0 = time.monotonic()
    with pytest.raises(ConnectionLostError, match="not retried"):
        robot.move_path(line_path(n=50, speed=0.1))
    assert time.monotonic() - t0 < 2.0
    assert not robot.is_connected
    emulator.clear_faults()  # the controller is back; nothing may resend the path
    time.sleep(0.5)
    assert [c for _, c in emulator.snapshot()["commands"]].count(45) == 1
    robot.reconnect()  # the operator's explicit action
    assert robot.state().program_running
    assert [c for _, c in emulator.snapshot()["commands"]].count(45) == 1


def test_stop_during_a_path_ends_the_motion(robot: URRTDERobot, emulator: Any) -> None:
    import threading

    errors: list[BaseException] = []

    def run() -> None:
        try:
            robot.move_path(line_path(n=50, speed=0.05))
        except BaseException as exc:
            errors.append(exc)

    th = threading.Thread(target=run)
    th.start()
    time.sleep(0.4)
    t_stop = time.monotonic()
    robot.stop()
    th.join(timeout=5)
    assert not th.is_alive()
    assert errors and isinstance(errors[0], ControlScriptError), errors
    snap = emulator.snapshot()
    # no motion after the stop took effect: allow the emulator one scheduling slice (on a
    # loaded 2-core machine a step already under way lands up to ~0.1 s late), far inside the
    # 1 s the station promises
    assert all(t <= t_stop + 0.2 for t, _ in snap["motion"])


def test_script_that_never_starts_is_a_clear_error_within_6s(emulator: Any) -> None:
    emulator.set_fault(script_never_starts=True)
    robot = _robot()
    t0 = time.perf_counter()
    try:
        with pytest.raises(ControlScriptError, match=r"control script never started .*\(ur_rtde: "):
            robot.connect()
        assert time.perf_counter() - t0 < 6.0
        assert not robot.is_connected
    finally:
        emulator.clear_faults()
