"""The sim backend: guard, validation before motion, timing, trajectory log, faults."""

from __future__ import annotations

import numpy as np
import pytest

from app.errors import SafetyError
from app.planning.toolpath import Toolpath
from app.robots import make_robot
from app.robots.config import SimRobotConfig
from app.robots.errors import (
    ConnectionLostError,
    DeviceNotConnectedError,
    EmergencyStopError,
    ProtectiveStopError,
)
from app.robots.robot import SafetyState
from app.robots.sim import SimRobot
from app.tools.sim_tool import SimTool
from tests.app.robots.paths import HOME_POSE, HOME_Q, TCP_OFFSET, line_path


@pytest.fixture
def robot() -> SimRobot:
    r = SimRobot(SimRobotConfig(tcp_offset=TCP_OFFSET))
    r.connect()
    return r


def test_commands_need_a_connection() -> None:
    r = SimRobot()
    with pytest.raises(DeviceNotConnectedError, match=r"Run \.connect\(\) first\."):
        r.state()
    with pytest.raises(DeviceNotConnectedError):
        r.move_path(line_path())
    with make_robot({"type": "sim"}) as r2:
        assert r2.is_connected
    assert not r2.is_connected


def test_path_runs_and_the_log_is_dense(robot: SimRobot) -> None:
    tp = line_path(speed=0.05)
    report = robot.move_path(tp)
    s = robot.trajectory.samples()
    assert np.allclose(s.tcp_positions[-1], tp.positions[-1], atol=1e-9)
    assert np.allclose(robot.state().tcp_pose[:3], tp.positions[-1], atol=1e-9)
    steps = np.linalg.norm(np.diff(s.tcp_positions, axis=0), axis=1)
    dts = np.diff(s.t)
    assert steps.max() <= 1e-3 + 1e-9 and dts.max() <= 0.008 + 1e-9
    speed = steps / dts
    assert speed.max() <= 0.05 * 1.02  # never faster than commanded
    # the seam part (after the approach) is covered at full speed, so the duration is close
    # to the estimate (which ignores acceleration)
    assert 0.9 * report.estimated_duration_s < s.t[-1] < 1.3 * report.estimated_duration_s
    assert s.tool_on.all()  # the line path runs with the tool on
    assert np.all(np.diff(s.t) > 0)


def test_blends_keep_the_speed_through_waypoints(robot: SimRobot) -> None:
    def min_inner_speed(blend: float) -> float:
        r = SimRobot(SimRobotConfig(tcp_offset=TCP_OFFSET))
        r.connect()
        start = r.state().tcp_pose
        # an L-shaped path: 5 cm along y, then 5 cm along x, corner at waypoint 1
        poses = np.tile(start, (3, 1))
        poses[1, 1] += 0.05
        poses[2, 1] += 0.05
        poses[2, 0] += 0.05
        r.move_path(Toolpath(poses[1:], 0.05, 0.5, [blend, 0.0], True, 0))
        s = r.trajectory.samples()
        v = np.linalg.norm(np.diff(s.tcp_positions, axis=0), axis=1) / np.diff(s.t)
        mid = (s.t[1:] > 0.3 * s.t[-1]) & (s.t[1:] < 0.7 * s.t[-1])
        # distance of the path from the sharp corner
        corner = poses[1, :3] + np.array([0, 0, 0])
        gap = np.min(np.linalg.norm(s.tcp_positions - corner, axis=1))
        return float(v[mid].min()), float(gap)

    v_sharp, gap_sharp = min_inner_speed(0.0)
    v_blend, gap_blend = min_inner_speed(0.01)
    assert v_sharp < 0.01  # stops at the corner
    assert v_blend > 0.03  # rounds it at speed
    assert gap_sharp < 1e-6 and 0.001 < gap_blend < 0.01


def test_tool_state_source_gates_the_logged_tool(robot: SimRobot) -> None:
    tool = SimTool()
    tool.connect()
    robot.tool_state_source = lambda: tool.running
    robot.move_path(line_path())
    assert not robot.trajectory.samples().tool_on.any()
    mark = robot.trajectory.mark()
    tool.enable()
    robot.move_path(line_path(start=robot.state().tcp_pose, drop_m=0.0, length_m=0.02, n=5))
    assert robot.trajectory.since(mark).tool_on.any()


def test_invalid_path_sends_nothing(robot: SimRobot) -> None:
    tp = line_path()
    poses = tp.poses.copy()
    poses[17, 2] = -0.2
    bad = Toolpath(poses, tp.speeds, tp.accelerations, tp.blend_radii, tp.tool_on, tp.pass_index)
    with pytest.raises(
        SafetyError, match=r"path rejected, nothing sent: waypoint 17: TCP z = -0.2 m"
    ):
        robot.move_path(bad)
    assert len(robot.trajectory) == 0 and robot.command_log == []
    assert np.allclose(robot.state().q, HOME_Q)


def test_move_joints_and_move_linear(robot: SimRobot) -> None:
    target = HOME_Q + np.array([0.3, 0.0, 0.0, 0.0, 0.0, 0.0])
    robot.move_joints(target, speed=1.0, accel=2.0)
    assert np.allclose(robot.state().q, target)
    # 0.3 rad at 1 rad/s, 2 rad/s^2: triangular? 1^2/2 = 0.5 > 0.3 -> triangle, 2*sqrt(0.3/2)
    assert robot.time_s == pytest.approx(2 * np.sqrt(0.3 / 2.0), rel=0.02)
    goal = robot.state().tcp_pose.copy()
    goal[2] -= 0.05
    robot.move_linear(goal, speed=0.1, accel=1.0)
    assert np.allclose(robot.state().tcp_pose[:3], goal[:3], atol=1e-9)
    with pytest.raises(SafetyError, match="moveJ rejected"):
        robot.move_joints(HOME_Q + np.r_[0, 0, 3.0, 0, 0, 0])


def test_protective_stop_cuts_the_motion_and_locks_until_unlocked(robot: SimRobot) -> None:
    robot.inject_fault("protective_stop", after_s=0.5)
    with pytest.raises(ProtectiveStopError, match=r"protective stop at t = 0\.500 s"):
        robot.move_path(line_path())
    s = robot.trajectory.samples()
    assert s.t[-1] <= 0.5 + 1e-9
    assert robot.state().safety is SafetyState.PROTECTIVE_STOP
    n = len(robot.trajectory)
    with pytest.raises(ProtectiveStopError, match="unlock_protective_stop"):
        robot.move_linear(HOME_POSE)
    assert len(robot.trajectory) == n  # nothing moved
    robot.unlock_protective_stop()
    robot.move_linear(HOME_POSE, 0.1, 1.0)
    assert np.allclose(robot.state().tcp_pose[:3], HOME_POSE[:3], atol=1e-9)


def test_emergency_stop_and_connection_loss(robot: SimRobot) -> None:
    robot.inject_fault("emergency_stop", after_s=0.1)
    with pytest.raises(EmergencyStopError):
        robot.move_path(line_path())
    with pytest.raises(EmergencyStopError):
        robot.move_path(line_path())
    robot.release_emergency_stop()
    robot.inject_fault("connection_lost", after_s=0.1)
    with pytest.raises(ConnectionLostError):
        robot.move_joints(HOME_Q)
    assert not robot.is_connected
    with pytest.raises(ValueError, match="fault kind"):
        robot.inject_fault("meteor", after_s=1)


def test_samples_record_the_waypoint_they_run_to(robot: SimRobot) -> None:
    tp = line_path(n=20)
    mark = robot.trajectory.mark()
    robot.move_path(tp)
    s = robot.trajectory.since(mark)
    assert np.all(np.diff(s.waypoint) >= 0) and s.waypoint[-1] == len(tp) - 1
    # each sample lies on the segment into its waypoint (y grows along the line)
    y = s.tcp_positions[:, 1]
    k = s.waypoint[1:]
    assert np.all(y[1:] <= tp.positions[k, 1] + 1e-6)
    robot.move_joints(robot.state().q)  # a joint move runs to no waypoint
    assert np.all(robot.trajectory.since(mark + len(s)).waypoint == -1)
