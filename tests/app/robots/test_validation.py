"""Shared validation: each limit rejects with the waypoint and the limit named; random and
malformed paths never reach a controller (sim and ur_rtde backends behind a spy)."""

from __future__ import annotations

import math
import re
from dataclasses import replace
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from app.errors import SafetyError
from app.planning.toolpath import Toolpath
from app.robots.config import RobotLimits, SimRobotConfig, URRTDERobotConfig
from app.robots.sim import SimRobot
from app.robots.ur_rtde_backend import URRTDERobot
from app.robots.validation import validate_joint_move, validate_toolpath
from calibration.se3 import matrix_to_pose, pose_to_matrix, rotation_about
from tests.app.robots.paths import HOME_POSE, HOME_Q, KIN, TCP_OFFSET, line_path

LIMITS = RobotLimits()
MESSAGE = re.compile(r"^(waypoint (\d+)|start): \S")
LIMIT_KEYS = {
    "finite",
    "workspace",
    "ik",
    "joint_limit",
    "joint_jump",
    "joint_speed",
    "tcp_speed",
    "tcp_accel",
    "wrist_singularity",
    "elbow_singularity",
    "shoulder_singularity",
    "blend",
    "path",
}


def _copy(tp: Toolpath, **arrays: Any) -> Toolpath:
    fields = {
        "poses": tp.poses.copy(),
        "speeds": tp.speeds.copy(),
        "accelerations": tp.accelerations.copy(),
        "blend_radii": tp.blend_radii.copy(),
        "tool_on": tp.tool_on.copy(),
        "pass_index": tp.pass_index.copy(),
    }
    fields.update(arrays)
    return Toolpath(**fields)


def _errors(tp: Toolpath) -> list[tuple[int, str, str]]:
    rep = validate_toolpath(tp, KIN, LIMITS, HOME_Q)
    return [(e.waypoint, e.limit, e.message) for e in rep.errors]


def test_a_good_path_passes_with_joint_solutions() -> None:
    tp = line_path()
    rep = validate_toolpath(tp, KIN, LIMITS, HOME_Q)
    assert rep.ok, rep.summary()
    assert rep.joint_solutions.shape == (50, 6)
    for q, pose in zip(rep.joint_solutions, tp.poses, strict=True):
        assert np.allclose(KIN.fk_pose(q)[:3], pose[:3], atol=1e-9)
    # nearest the previous one: consecutive waypoints 2 mm apart differ by little
    assert np.max(np.abs(np.diff(rep.joint_solutions, axis=0))) < 0.05
    assert rep.estimated_duration_s > 0.098 / 0.05
    rep.raise_if_failed()  # no error


def _poses_with(k: int, **changes: float) -> np.ndarray:
    tp = line_path(n=10)
    poses = tp.poses.copy()
    for axis, value in changes.items():
        poses[k, "xyz".index(axis)] = value
    return poses


@pytest.mark.parametrize(
    ("mutate", "waypoint", "limit", "text"),
    [
        (
            lambda tp: _copy(tp, poses=_poses_with(4, x=math.nan)),
            4,
            "finite",
            "pose must be finite",
        ),
        (
            lambda tp: _copy(tp, speeds=np.r_[tp.speeds[:3], -0.1, tp.speeds[4:]]),
            3,
            "finite",
            "speed",
        ),
        (
            lambda tp: _copy(tp, speeds=np.r_[tp.speeds[:3], 0.9, tp.speeds[4:]]),
            3,
            "tcp_speed",
            "TCP speed 0.9 m/s > 0.5 m/s",
        ),
        (
            lambda tp: _copy(tp, accelerations=np.full(10, 9.0)),
            0,
            "tcp_accel",
            "TCP acceleration 9 m/s^2",
        ),
        (
            lambda tp: _copy(tp, poses=_poses_with(6, z=-0.05)),
            6,
            "workspace",
            "z = -0.05 m outside the workspace box",
        ),
        (
            lambda tp: _copy(tp, poses=_poses_with(6, x=0.84, y=0.84, z=1.0)),
            6,
            "ik",
            "no IK solution",
        ),
        (
            lambda tp: _copy(tp, blend_radii=np.r_[0.0, 0.0, 0.05, np.zeros(7)]),
            2,
            "blend",
            "half the shorter adjacent segment",
        ),
        (
            lambda tp: _copy(tp, blend_radii=np.r_[np.zeros(9), 0.001]),
            9,
            "blend",
            "at the last waypoint",
        ),
    ],
)
def test_each_limit_names_the_waypoint_and_the_limit(
    mutate: Any, waypoint: int, limit: str, text: str
) -> None:
    errors = _errors(mutate(line_path(n=10)))
    assert errors, "expected a rejection"
    hits = [e for e in errors if e[0] == waypoint and e[1] == limit]
    assert hits, errors
    assert hits[0][2].startswith(f"waypoint {waypoint}: ")
    assert text in hits[0][2]


def test_blend_radii_must_fit_in_the_segment_between_them() -> None:
    tp = line_path(n=10)  # segments 10.9 mm
    seg = float(np.linalg.norm(tp.positions[1] - tp.positions[0]))
    radii = np.zeros(10)
    radii[3] = radii[4] = 0.5 * seg  # each legal alone (<= half), together = the segment
    assert validate_toolpath(_copy(tp, blend_radii=radii), KIN, LIMITS, HOME_Q).ok
    radii[4] = 0.5 * seg + 1e-4
    errors = _errors(_copy(tp, blend_radii=radii))
    assert any(e[0] == 3 and e[1] == "blend" and "> segment length" in e[2] for e in errors), errors


def test_joint_jump_reports_joint_and_size() -> None:
    limits = replace_limits(max_joint_jump_rad=0.05, segment_check_step_m=0.5)
    tp = line_path(n=3, length_m=0.2)
    rep = validate_toolpath(tp, KIN, limits, HOME_Q)
    jumps = [e for e in rep.errors if e.limit == "joint_jump"]
    assert jumps
    assert re.match(r"^waypoint \d+: joint \d jump \d\.\d+ rad > 0\.05 rad$", jumps[0].message), (
        jumps[0].message
    )


def replace_limits(**kw: Any) -> RobotLimits:
    return RobotLimits(**{**LIMITS.model_dump(), **kw})


def test_fast_reorientation_breaks_the_joint_speed_limit() -> None:
    tp = line_path(n=5)
    poses = tp.poses.copy()
    T = pose_to_matrix(poses[2])
    T[:3, :3] = T[:3, :3] @ rotation_about([0, 0, 1], 3.0)  # turn about the tool axis
    poses[2] = matrix_to_pose(T)
    errors = _errors(_copy(tp, poses=poses))
    speed = [e for e in errors if e[1] == "joint_speed"]
    assert speed and speed[0][0] == 2
    assert "joint 6 speed" in speed[0][2] and "> 3.142 rad/s" in speed[0][2]


def test_wrist_singularity_is_rejected() -> None:
    # q5 = 0: the wrist is singular. Its TCP pose as a one-waypoint path from home.
    q = np.array([0.0, -1.5708, 1.5708, -1.5708, 0.02, 0.0])
    path = Toolpath(KIN.fk_pose(q).reshape(1, 6), [0.05], [0.5], [0.0], [False], [-1])
    rep = validate_toolpath(path, KIN, LIMITS, q)
    assert not rep.ok
    assert any(e.limit == "wrist_singularity" and "|sin q5|" in e.message for e in rep.errors), (
        rep.errors
    )


def test_elbow_and_shoulder_singularities_are_rejected() -> None:
    q = np.array([0.0, -1.5708, 0.01, -1.5708, -1.5708, 0.0])  # arm straight up
    path = Toolpath(KIN.fk_pose(q).reshape(1, 6), [0.05], [0.5], [0.0], [False], [-1])
    rep = validate_toolpath(path, KIN, LIMITS, q)
    assert any(e.limit == "elbow_singularity" for e in rep.errors), rep.errors
    assert any(e.limit == "shoulder_singularity" for e in rep.errors), rep.errors


def test_bad_start_and_empty_path() -> None:
    tp = line_path(n=3)
    rep = validate_toolpath(tp, KIN, LIMITS, [0, 0, 4.0, 0, 0, 0])
    assert rep.errors[0].message.startswith("start: joint 3 at 4 rad outside")
    empty = Toolpath(
        np.zeros((0, 6)), np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0, bool), np.zeros(0, int)
    )
    assert validate_toolpath(empty, KIN, LIMITS, HOME_Q).errors[0].limit == "path"


def test_joint_move_validation() -> None:
    assert validate_joint_move(HOME_Q + 0.1, KIN, LIMITS, HOME_Q, 1.0, 1.0).ok
    rep = validate_joint_move(HOME_Q + np.r_[0, 0, 2.0, 0, 0, 0], KIN, LIMITS, HOME_Q, 1.0, 1.0)
    assert rep.errors[0].message.startswith("waypoint 0: joint 3 at")
    assert (
        validate_joint_move(HOME_Q, KIN, LIMITS, HOME_Q, 4.0, 1.0).errors[0].limit == "joint_speed"
    )
    down = HOME_Q + np.r_[0, 0.9, 0, 0, 0, 0]  # shoulder down: the TCP goes under the table
    assert validate_joint_move(down, KIN, LIMITS, HOME_Q, 1.0, 1.0).errors[0].limit == "workspace"


# --------------------------------------------------------------------------- random paths
DEFECTS = (
    "none",
    "nan",
    "inf",
    "speed",
    "fast",
    "accel",
    "box",
    "unreachable",
    "inside",
    "blend",
    "last_blend",
    "flip",
)
EXPECTED = {
    "nan": "finite",
    "inf": "finite",
    "speed": "finite",
    "fast": "tcp_speed",
    "accel": "tcp_accel",
    "box": "workspace",
    "unreachable": "ik",
    "inside": "ik",
    "blend": "blend",
    "last_blend": "blend",
    "flip": "joint_speed",
}


def random_path(rng: np.random.Generator) -> tuple[Toolpath, str, int]:
    """A clean short path near the home pose, then (maybe) one defect at waypoint k."""
    n = int(rng.integers(2, 12))
    start = HOME_POSE.copy()
    start[:3] += rng.uniform([-0.12, -0.12, -0.12], [0.12, 0.12, 0.05])
    steps = rng.uniform(-1, 1, (n, 3))
    steps /= np.linalg.norm(steps, axis=1, keepdims=True)
    steps *= rng.uniform(0.002, 0.01, (n, 1))
    poses = np.tile(start, (n, 1))
    poses[:, :3] += np.cumsum(steps, axis=0)
    tilt = rng.uniform(-0.08, 0.08, 3)
    R = pose_to_matrix(start)[:3, :3] @ pose_to_matrix([0, 0, 0, *tilt])[:3, :3]
    rv = matrix_to_pose(np.block([[R, np.zeros((3, 1))], [np.zeros((1, 3)), np.ones((1, 1))]]))[3:]
    poses[:, 3:] = rv
    seg = np.linalg.norm(np.diff(poses[:, :3], axis=0), axis=1)
    radii = np.zeros(n)
    if n > 2:
        radii[1:-1] = 0.4 * np.minimum(seg[:-1], seg[1:]) * rng.uniform(0, 1, n - 2)
    speeds = rng.uniform(0.02, 0.2, n)
    accel = rng.uniform(0.3, 1.5, n)
    defect = DEFECTS[int(rng.integers(len(DEFECTS)))]
    k = int(
        rng.integers(1 if defect == "blend" else 0, n - 1 if defect == "blend" and n > 2 else n)
    )
    if defect == "blend" and n <= 2:
        defect = "last_blend"
    if defect == "nan":
        poses[k, int(rng.integers(6))] = math.nan
    elif defect == "inf":
        poses[k, int(rng.integers(6))] = -math.inf
    elif defect == "speed":
        speeds[k] = [0.0, -0.1, math.nan][int(rng.integers(3))]
    elif defect == "fast":
        speeds[k] = rng.uniform(0.6, 5.0)
    elif defect == "accel":
        accel[k] = rng.uniform(3.0, 50.0)
    elif defect == "box":
        poses[k, 2] = rng.uniform(-0.3, 0.0)
    elif defect == "unreachable":
        poses[k, :3] = [0.84, 0.84, 1.05]
    elif defect == "inside":
        poses[k, :3] = [0.0, 0.0, 0.5]
    elif defect == "blend":
        radii[k] = 0.5 * min(seg[k - 1], seg[k]) + rng.uniform(1e-4, 0.01)
    elif defect == "last_blend":
        k = n - 1
        radii[k] = rng.uniform(1e-4, 0.01)
    elif defect == "flip":
        T = pose_to_matrix(poses[k])
        T[:3, :3] = T[:3, :3] @ rotation_about([0, 0, 1], rng.uniform(2.5, 3.1))
        poses[k] = matrix_to_pose(T)
        speeds[k] = 0.2
    tp = Toolpath(poses, speeds, accel, radii, True, 0)
    return tp, defect, k


class SpyURRobot(URRTDERobot):
    """The real ur_rtde backend with the driver replaced by a recorder."""

    def __init__(self) -> None:
        super().__init__(
            URRTDERobotConfig(host="127.0.0.1", tcp_offset=TCP_OFFSET, prestart_driver=False)
        )
        self._proc = SimpleNamespace(poll=lambda: None)  # "alive"
        self.calls: list[str] = []

    def _call(self, method: str, deadline_s: float, **kwargs: Any) -> Any:
        if method == "state":
            return {
                "q": HOME_Q.tolist(),
                "tcp_pose": HOME_POSE.tolist(),
                "safety_status_bits": 1,
                "protective_stop": False,
                "emergency_stop": False,
                "program_running": True,
                "connected": True,
                "timestamp": 0.0,
            }
        self.calls.append(method)
        return True


def _run_random_paths(count: int, seed: int) -> dict[str, int]:
    rng = np.random.default_rng(seed)
    sim = SimRobot(SimRobotConfig(tcp_offset=TCP_OFFSET))
    sim.connect()
    spy = SpyURRobot()
    counts = {"valid": 0, "invalid": 0}
    for i in range(count):
        tp, defect, k = random_path(rng)
        rep = validate_toolpath(tp, KIN, LIMITS, HOME_Q)
        for err in rep.errors:
            m = MESSAGE.match(err.message)
            assert m, err.message
            assert err.limit in LIMIT_KEYS
            if m.group(2) is not None:
                assert int(m.group(2)) == err.waypoint
        if defect == "none":
            assert rep.ok, f"path {i}: a clean path was rejected: {rep.summary()}"
        else:
            assert not rep.ok, f"path {i}: defect {defect} at {k} not caught"
            # a turn too fast for the joints shows on the move into k or, when the move into k
            # is a long approach, on the move back out of it
            at = (k, k + 1) if defect == "flip" else (k,)
            assert any(e.waypoint in at and e.limit == EXPECTED[defect] for e in rep.errors), (
                f"path {i}: defect {defect} at {k}: {[e.message for e in rep.errors]}"
            )
        # Both backends: an invalid path sends nothing; a valid one exactly one command.
        sim.set_joint_positions(HOME_Q)
        before_log, before_traj = len(sim.command_log), len(sim.trajectory)
        spy_before = len(spy.calls)
        if rep.ok:
            if i % 10 == 0:  # executing is slower than validating; a sample is enough
                sim.move_path(tp)
                assert len(sim.command_log) == before_log + 1
            spy.move_path(tp)
            assert spy.calls[spy_before:] == ["move_path"]
            counts["valid"] += 1
        else:
            with pytest.raises(SafetyError, match="nothing sent"):
                sim.move_path(tp)
            with pytest.raises(SafetyError, match="nothing sent"):
                spy.move_path(tp)
            assert len(sim.command_log) == before_log and len(sim.trajectory) == before_traj
            assert len(spy.calls) == spy_before
            counts["invalid"] += 1
    return counts


def test_400_random_and_malformed_paths_never_send_an_invalid_command() -> None:
    counts = _run_random_paths(400, seed=3)
    assert counts["valid"] > 15 and counts["invalid"] > 300


@pytest.mark.slow
def test_10000_random_and_malformed_paths_never_send_an_invalid_command() -> None:
    counts = _run_random_paths(10_000, seed=2026)
    assert counts["valid"] > 500 and counts["invalid"] > 7000


def test_report_serialises() -> None:
    rep = validate_toolpath(line_path(n=4), KIN, LIMITS, HOME_Q)
    d = rep.to_dict()
    assert d["ok"] is True and d["waypoints"] == 4 and len(d["joint_solutions"]) == 4
    bad = validate_toolpath(_copy(line_path(n=4), speeds=np.full(4, -1.0)), KIN, LIMITS, HOME_Q)
    assert bad.to_dict()["errors"][0]["waypoint"] == 0
    with pytest.raises(
        SafetyError, match=r"waypoint 0: speed must be finite and > 0 m/s, got -1.0 \(and 3 more\)"
    ):
        bad.raise_if_failed()
    _ = replace  # dataclasses.replace kept for readers extending the limits
