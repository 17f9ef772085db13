"""Capture routine for hand-eye data, and a simulated station whose true answer is known.

:func:`capture_views` drives any robot and camera that satisfy two small protocols — the station
backends in ``app/robots`` and ``app/cameras`` do, and so do the simulated ones here:

- robot: ``move_joints(q)``, ``move_linear(pose)`` and ``state()`` whose ``base_from_flange`` is
  the flange pose the controller reports (a 4x4 or a UR pose ``[x, y, z, rx, ry, rz]``);
- camera: ``capture()`` returning an image (uint8, gray or BGR) or a frame with ``.image``
  (``app.cameras.Frame``).

The robot visits each target of a pose list — ``{"joints": [6 angles]}`` (moveJ) or
``{"tcp_pose": [x, y, z, rx, ry, rz]}`` (moveL of the robot's TCP, as ``move_linear`` takes it)
— waits ``settle_s`` for vibration to die out, reads back the flange pose it actually reached
(never the commanded one: hand-eye needs ``base_from_flange``, whatever TCP is set), captures,
and saves ``view_NNN.png``. ``poses.json`` (the
format :func:`calibration.handeye.load_pose_file` reads) is written atomically at the end, so an
aborted capture leaves no pose file that claims views it does not have.

The simulated station (:class:`SimCalibrationStation`) puts a chessboard at a known base pose,
renders it through a wrist camera (with distortion) mounted at a known ``flange_from_camera``,
adds image noise to the pictures and pose noise to the reported flange poses (the controller's
repeatability), so every estimate can be compared with the truth.
"""

from __future__ import annotations

import os
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from app.errors import InputError
from app.io_utils import write_image, write_json
from calibration.boards import Chessboard, pixel_grid_rays, project_board, render_chessboard
from calibration.camera import CameraModel
from calibration.handeye import parse_pose, pose_list
from calibration.se3 import (
    invert,
    look_at,
    make_transform,
    pose_to_matrix,
    rotvec_to_matrix,
    transform_points,
)

Array = NDArray[np.float64]
Image = NDArray[np.uint8]


class RobotStateLike(Protocol):
    @property
    def base_from_flange(self) -> Any: ...


class CaptureRobot(Protocol):
    def move_joints(self, q: Sequence[float]) -> Any: ...

    def move_linear(self, pose: Sequence[float]) -> Any: ...

    def state(self) -> RobotStateLike: ...


class CaptureCamera(Protocol):
    def capture(self) -> Any: ...


def capture_views(
    robot: CaptureRobot,
    camera: CaptureCamera,
    targets: Sequence[dict[str, Any]],
    out_dir: str | os.PathLike[str],
    settle_s: float = 0.5,
) -> Path:
    """Visit every target, save each image and reported flange pose; returns poses.json's path."""
    out = Path(out_dir)
    views: list[dict[str, Any]] = []
    for i, target in enumerate(targets):
        where = f"targets[{i}]"
        if "joints" in target:
            q = [float(x) for x in target["joints"]]
            if len(q) != 6:
                raise InputError(f"{where}.joints: expected 6 joint angles, got {len(q)}")
            robot.move_joints(q)
        elif "tcp_pose" in target:
            T = parse_pose(target["tcp_pose"], f"{where}.tcp_pose")
            robot.move_linear(pose_list(T))
        else:
            raise InputError(f"{where}: expected 'joints' or 'tcp_pose', got {sorted(target)}")
        if settle_s > 0:
            time.sleep(settle_s)
        state = robot.state()
        reached = parse_pose(state.base_from_flange, f"robot state at {where}")
        shot = camera.capture()
        image = np.asarray(getattr(shot, "image", shot))
        if image.dtype != np.uint8 or image.ndim not in (2, 3):
            raise InputError(
                f"camera at {where}: expected a uint8 image, got {image.dtype} {image.shape}"
            )
        name = f"view_{i:03d}.png"
        write_image(out / name, image)
        view: dict[str, Any] = {"image": name, "base_from_flange": pose_list(reached)}
        joints = getattr(state, "q", None)
        if joints is not None:  # joint angles too, where the robot reports them
            view["q"] = [float(x) for x in np.asarray(joints).ravel()]
        views.append(view)
    return write_json(
        out / "poses.json",
        {"frame": "base_from_flange", "units": "m, rad (UR axis-angle)", "views": views},
    )


# --- UR5e forward kinematics for the simulated robot's moveJ ----------------------------------

UR5E_A = (0.0, -0.425, -0.3922, 0.0, 0.0, 0.0)
UR5E_D = (0.1625, 0.0, 0.0, 0.1333, 0.0997, 0.0996)
UR5E_ALPHA = (np.pi / 2, 0.0, 0.0, np.pi / 2, -np.pi / 2, 0.0)


def ur5e_base_from_flange(q: ArrayLike) -> Array:
    """Standard-DH forward kinematics (DESIGN.md's table). Kept here so the simulated
    calibration station has no dependency on the robot layer being written in parallel."""
    T = np.eye(4)
    for qi, a, d, al in zip(
        np.asarray(q, dtype=np.float64), UR5E_A, UR5E_D, UR5E_ALPHA, strict=True
    ):
        ct, st, ca, sa = np.cos(qi), np.sin(qi), np.cos(al), np.sin(al)
        T = T @ np.array(
            [
                [ct, -st * ca, st * sa, a * ct],
                [st, ct * ca, -ct * sa, a * st],
                [0, sa, ca, d],
                [0, 0, 0, 1],
            ]
        )
    return T


# --- the simulated station ---------------------------------------------------------------------


def perturb(T: Array, rng: np.random.Generator, sigma_m: float, sigma_deg: float) -> Array:
    """``T`` with Gaussian noise, ``sigma_m`` per translation axis and ``sigma_deg`` per rotation
    axis (base axes, about the flange origin)."""
    dR = rotvec_to_matrix(rng.normal(0.0, np.radians(sigma_deg), 3))
    dt = rng.normal(0.0, sigma_m, 3)
    return make_transform(dR @ T[:3, :3], T[:3, 3] + dt)


@dataclass(frozen=True)
class SimState:
    base_from_flange: Array


@dataclass
class SimWristRobot:
    """A robot that goes exactly where it is sent and reports that pose with noise.

    Its TCP is the flange, so ``move_linear`` takes flange poses."""

    rng: np.random.Generator
    pose_noise_m: float = 1e-4
    pose_noise_deg: float = 0.05
    true_base_from_flange: Array = field(default_factory=lambda: np.eye(4))

    def move_joints(self, q: Sequence[float]) -> None:
        self.true_base_from_flange = ur5e_base_from_flange(q)

    def move_linear(self, pose: Sequence[float]) -> None:
        self.true_base_from_flange = pose_to_matrix(pose)

    def state(self) -> SimState:
        return SimState(
            perturb(self.true_base_from_flange, self.rng, self.pose_noise_m, self.pose_noise_deg)
        )


@dataclass
class SimWristCamera:
    """Renders the station's board from wherever the robot's flange truly is."""

    station: SimCalibrationStation
    robot: SimWristRobot

    def capture(self) -> Image:
        return self.station.render(self.robot.true_base_from_flange)


@dataclass
class SimCalibrationStation:
    """A board at ``base_from_board`` seen by ``camera`` (whose ``flange_from_camera`` is the
    truth) on a wrist. ``image_noise`` is the Gaussian grey-level sigma added to each picture."""

    camera: CameraModel
    board: Chessboard
    base_from_board: Array
    image_noise: float = 2.0
    supersample: int = 3
    seed: int = 0
    rng: np.random.Generator = field(init=False)
    _rays: Array | None = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        if self.camera.flange_from_camera is None:
            raise ValueError("the simulated camera needs its true flange_from_camera")
        self.rng = np.random.default_rng(self.seed)

    @property
    def flange_from_camera(self) -> Array:
        assert self.camera.flange_from_camera is not None
        return self.camera.flange_from_camera

    def camera_from_board(self, base_from_flange: Array) -> Array:
        return invert(base_from_flange @ self.flange_from_camera) @ self.base_from_board

    def render(self, base_from_flange: Array) -> Image:
        if self._rays is None:  # the rays depend only on the intrinsics: compute them once
            self._rays = pixel_grid_rays(self.camera, self.supersample)
        image = render_chessboard(
            self.camera,
            self.camera_from_board(base_from_flange),
            self.board,
            supersample=self.supersample,
            rays=self._rays,
        )
        noisy = image.astype(np.float64) + self.rng.normal(0.0, self.image_noise, image.shape)
        out: Image = np.clip(np.rint(noisy), 0, 255).astype(np.uint8)
        return out

    def true_corners(self, base_from_flange: Array) -> Array:
        return project_board(self.camera, self.camera_from_board(base_from_flange), self.board)

    def _board_in_view(self, base_from_flange: Array) -> bool:
        return board_in_view(self.camera, self.board, self.camera_from_board(base_from_flange))

    def targets(self, n: int, distance: float = 0.3, max_tilt_deg: float = 40.0) -> list[Array]:
        """``n`` flange poses from which the wrist camera sees the whole board."""
        return plan_hand_eye_targets(
            self.camera,
            self.board,
            self.base_from_board,
            self.flange_from_camera,
            n,
            self.rng,
            distance=distance,
            max_tilt_deg=max_tilt_deg,
        )


def board_in_view(
    camera: CameraModel, board: Chessboard, camera_from_board: Array, margin_px: float = 3.0
) -> bool:
    """All squares and a strip of the white border (0.3 square wide) are in the image:
    ``findChessboardCorners`` fails on a board whose outer squares are cut off."""
    sq, c, r = board.square, board.cols, board.rows
    lo, hi_x, hi_y = -1.3 * sq, (c + 0.3) * sq, (r + 0.3) * sq
    sheet = np.array([[lo, lo, 0], [hi_x, lo, 0], [hi_x, hi_y, 0], [lo, hi_y, 0]])
    uv = camera.project(transform_points(camera_from_board, sheet))
    return bool(
        np.all(np.isfinite(uv))
        and np.all((uv > margin_px) & (uv < np.array(camera.size) - 1 - margin_px))
    )


def plan_hand_eye_targets(
    camera: CameraModel,
    board: Chessboard,
    base_from_board: Array,
    flange_from_camera: Array,
    n: int,
    rng: np.random.Generator,
    distance: float = 0.3,
    max_tilt_deg: float = 40.0,
    max_roll_deg: float = 45.0,
) -> list[Array]:
    """``n`` ``base_from_flange`` poses for a hand-eye capture around a board.

    The camera looks at the board's centre from ``distance`` (±10 %), tilted 8°..``max_tilt_deg``
    from the board normal at a random azimuth and rolled up to ±``max_roll_deg`` about its
    axis, so that the motions rotate about many axes (hand-eye needs at least two; the error
    shrinks with larger rotations). Only poses that show the whole board are kept. On a real
    station ``base_from_board`` (touch two corners) and ``flange_from_camera`` (the mount's
    drawing) need only be roughly right; check reach and collisions before running the list.
    """
    centre_board = np.array(
        [(board.cols - 1) * board.square / 2, (board.rows - 1) * board.square / 2, 0.0]
    )
    centre = base_from_board[:3, :3] @ centre_board + base_from_board[:3, 3]
    # The side of the board the camera looks from: against the board's z (into the board).
    normal = -base_from_board[:3, 2]
    helper = np.array([1.0, 0.0, 0.0]) if abs(normal[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(normal, helper)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(normal, e1)
    poses: list[Array] = []
    attempts = 0
    while len(poses) < n:
        attempts += 1
        if attempts > 200 * n:
            raise InputError(
                f"hand-eye targets: found only {len(poses)} of {n} poses that show the whole "
                f"board at {distance} m; expected a larger distance or a smaller board"
            )
        tilt = np.radians(rng.uniform(8.0, max_tilt_deg))
        azimuth = rng.uniform(0, 2 * np.pi)
        direction = np.cos(tilt) * normal + np.sin(tilt) * (
            np.cos(azimuth) * e1 + np.sin(azimuth) * e2
        )
        eye = centre + distance * rng.uniform(0.9, 1.1) * direction
        aim = centre + rng.normal(0.0, 0.01, 3)
        base_from_camera = look_at(eye, aim, up=e2)
        roll = rotvec_to_matrix([0.0, 0.0, np.radians(rng.uniform(-max_roll_deg, max_roll_deg))])
        base_from_camera[:3, :3] = base_from_camera[:3, :3] @ roll
        base_from_flange = base_from_camera @ invert(flange_from_camera)
        if board_in_view(camera, board, invert(base_from_camera) @ base_from_board):
            poses.append(base_from_flange)
    return poses


def default_station(seed: int = 0, image_noise: float = 2.0) -> SimCalibrationStation:
    """A 640x480 wrist camera with a real lens's distortion, 60 mm off the flange, and the
    9x6 / 20 mm board lying face up on the table at (0.45, -0.10) m."""
    flange_from_camera = make_transform(
        rotvec_to_matrix([0.02, -0.03, np.radians(90)]), [0.035, -0.06, 0.045]
    )
    camera = CameraModel(
        width=640,
        height=480,
        camera_matrix=np.array([[620.0, 0.0, 322.0], [0.0, 618.0, 238.5], [0.0, 0.0, 1.0]]),
        distortion=np.array([-0.12, 0.05, 0.0008, -0.0005, 0.0]),
        name="wrist_sim",
        flange_from_camera=flange_from_camera,
    )
    # Face up: the board's z (into the board) points down into the table.
    # (Rz(0.3) @ Rx(pi): turned 0.3 rad on the table, flat on z = 0.)
    base_from_board = make_transform(
        rotvec_to_matrix([0.0, 0.0, 0.3]) @ rotvec_to_matrix([np.pi, 0.0, 0.0]), [0.45, -0.10, 0.0]
    )
    return SimCalibrationStation(
        camera, Chessboard(9, 6, 0.02), base_from_board, image_noise, seed=seed
    )


@dataclass(frozen=True)
class HandEyeSample:
    """Numeric hand-eye data: what a station would record, plus the truth."""

    base_from_flange: list[Array]  # as reported (noisy)
    corners: list[Array]  # detected corners (true projection + pixel noise)
    flange_from_camera: Array  # truth
    base_from_board: Array  # truth


def sample_hand_eye(
    station: SimCalibrationStation,
    n: int,
    pixel_noise_px: float,
    pose_noise_m: float = 1e-4,
    pose_noise_deg: float = 0.05,
) -> HandEyeSample:
    """Corner-level simulation (no rendering): true projections plus Gaussian pixel noise,
    reported poses with pose noise. Fast enough for many benchmark trials."""
    rng = station.rng
    poses = station.targets(n)
    corners = [
        station.true_corners(T) + rng.normal(0.0, pixel_noise_px, (station.board.count, 2))
        for T in poses
    ]
    reported = [perturb(T, rng, pose_noise_m, pose_noise_deg) for T in poses]
    return HandEyeSample(reported, corners, station.flange_from_camera, station.base_from_board)


def render_board_views(
    station: SimCalibrationStation, n: int, distance: float = 0.3
) -> list[tuple[Array, Image]]:
    """``n`` rendered views of the station's board: (true camera_from_board, image) each.

    The same wrist poses that hand-eye uses give varied board poses for intrinsics tests.
    """
    views = []
    for base_from_flange in station.targets(n, distance=distance):
        views.append(
            (station.camera_from_board(base_from_flange), station.render(base_from_flange))
        )
    return views
