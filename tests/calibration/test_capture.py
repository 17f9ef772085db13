"""Capture routine against the small robot/camera protocols, and the simulated station."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest

from app.errors import InputError
from calibration.boards import detect_chessboard
from calibration.capture import (
    SimWristCamera,
    SimWristRobot,
    capture_views,
    default_station,
    perturb,
    ur5e_base_from_flange,
)
from calibration.handeye import load_pose_file, pose_list
from calibration.point_set import transform_error


@pytest.mark.parametrize(
    ("q", "flange"),
    [
        ([0, 0, 0, 0, 0, 0], (-0.8172, -0.2329, 0.0628)),
        ([0, -np.pi / 2, 0, -np.pi / 2, 0, 0], (0.0, -0.2329, 1.0794)),
        ([0.1, -1.5, 1.5, -1.5, -1.5, 0.2], (-0.4981, -0.19103, 0.48028)),
    ],
)
def test_sim_forward_kinematics_matches_design_check_vectors(
    q: list[float], flange: tuple[float, ...]
) -> None:
    assert np.allclose(ur5e_base_from_flange(q)[:3, 3], flange, atol=1e-4)


def test_capture_writes_images_and_reported_poses(tmp_path: Path) -> None:
    station = default_station(seed=4)
    station.supersample = 2
    robot = SimWristRobot(np.random.default_rng(0))
    camera = SimWristCamera(station, robot)
    poses = station.targets(3)
    targets: list[dict[str, Any]] = [{"tcp_pose": pose_list(T)} for T in poses]
    targets.append({"joints": [0.1, -1.5, 1.5, -1.5, -1.5, 0.2]})
    path = capture_views(robot, camera, targets, tmp_path / "cap", settle_s=0.0)
    entries = load_pose_file(path)
    assert [e.image.name for e in entries] == [f"view_{i:03d}.png" for i in range(4)]
    for entry, T in zip(entries, poses, strict=False):
        assert entry.image.is_file()
        deg, m = transform_error(entry.base_from_flange, T)
        assert 0 < m < 1e-3 and deg < 0.5  # the reported pose, with the robot's noise
        image = cv2.imread(str(entry.image), cv2.IMREAD_GRAYSCALE)
        assert image.shape == (480, 640)
        assert detect_chessboard(image, station.board) is not None
    assert np.allclose(entries[3].base_from_flange[:3, 3], (-0.4981, -0.19103, 0.48028), atol=2e-3)


def test_capture_refuses_bad_targets(tmp_path: Path) -> None:
    station = default_station(seed=4)
    robot = SimWristRobot(np.random.default_rng(0))
    camera = SimWristCamera(station, robot)
    with pytest.raises(InputError, match=r"targets\[0\]: expected 'joints' or 'tcp_pose'"):
        capture_views(robot, camera, [{"pose": [0] * 6}], tmp_path)
    with pytest.raises(InputError, match=r"targets\[0\]\.joints"):
        capture_views(robot, camera, [{"joints": [0, 0]}], tmp_path)
    assert not (tmp_path / "poses.json").exists()


def test_targets_show_the_whole_board_with_varied_rotations() -> None:
    station = default_station(seed=9)
    poses = station.targets(10)
    for T in poses:
        uv = station.true_corners(T)
        assert np.all((uv > 0) & (uv < [640, 480]))
    angles = [transform_error(poses[0], T)[0] for T in poses[1:]]
    assert max(angles) > 20.0


def test_perturb_has_the_requested_size() -> None:
    rng = np.random.default_rng(0)
    T = np.eye(4)
    samples = [perturb(T, rng, 1e-4, 0.05) for _ in range(2000)]
    t = np.array([s[:3, 3] for s in samples])
    assert np.std(t, axis=0) == pytest.approx([1e-4] * 3, rel=0.1)


def test_capture_accepts_frames_and_records_joints(tmp_path: Path) -> None:
    """The station backends return a Frame (``.image``) and a state with ``q``."""
    from dataclasses import dataclass

    @dataclass
    class State:
        base_from_flange: np.ndarray
        q: np.ndarray

    @dataclass
    class Frame:
        image: np.ndarray

    class Robot:
        def __init__(self) -> None:
            self.q = np.zeros(6)
            self.moves: list[str] = []

        def move_joints(self, q: Any) -> None:
            self.q = np.asarray(q, dtype=np.float64)
            self.moves.append("J")

        def move_linear(self, pose: Any) -> None:
            self.moves.append("L")

        def state(self) -> State:
            return State(ur5e_base_from_flange(self.q), self.q)

    class Camera:
        def capture(self) -> Frame:
            return Frame(np.full((48, 64, 3), 7, np.uint8))

    robot = Robot()
    q = [0.1, -1.5, 1.5, -1.5, -1.5, 0.2]
    path = capture_views(
        robot,
        Camera(),
        [{"joints": q}, {"tcp_pose": [0.4, 0, 0.3, 3.14, 0, 0]}],
        tmp_path,
        settle_s=0.0,
    )
    data = __import__("json").loads(path.read_text())
    assert robot.moves == ["J", "L"]
    assert data["views"][0]["q"] == pytest.approx(q)
    assert cv2.imread(str(tmp_path / "view_001.png")).shape == (48, 64, 3)
