"""Builds a station from its config: cameras, robot, tool, seam model, and (for the simulated
station) the world they see and act on. ``Station`` is what the cleaning cycle talks to."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from app.cameras.camera import Camera
from app.cameras.opencv_camera import OpenCVCamera
from app.cameras.replay import ReplayCamera
from app.cameras.sim import SimCamera
from app.cycle import CornerTask, CycleSettings, ExecutedPass
from app.errors import InputError
from app.station_config import (
    CameraConfig,
    CleaningConfig,
    OpenCVCameraConfig,
    ReplayCameraConfig,
    SimCameraConfig,
    StationConfig,
)
from calibration.camera import CameraModel
from calibration.camera_io import load_camera
from calibration.se3 import invert, pose_to_matrix

Array = NDArray[np.float64]


def _resolve(path: Path, base_dir: Path) -> Path:
    return path if path.is_absolute() else base_dir / path


def _camera_model(cfg: CameraConfig, role: str, base_dir: Path) -> CameraModel:
    if cfg.camera_file is not None:
        model = load_camera(_resolve(cfg.camera_file, base_dir))
    elif isinstance(cfg, SimCameraConfig):
        from datasets.synthetic.cameras import fixed_camera, wrist_camera

        model = fixed_camera() if role == "fixed" else wrist_camera()
    else:  # the config model makes camera_file required for real cameras
        raise InputError(f"cameras.{role}.camera_file: required")
    mount = "base_from_camera" if role == "fixed" else "flange_from_camera"
    if getattr(model, mount) is None:
        raise InputError(f"cameras.{role}.camera_file: the {role} camera needs '{mount}'")
    return model


class Station:
    """Implements the cycle's Station protocol for both the simulated and the real station."""

    def __init__(self, config: StationConfig, config_path: Path) -> None:
        from app.robots.robot import make_robot
        from app.tools import make_tool

        self.config = config
        base_dir = config_path.parent.parent if config_path.parent.name == "configs" else Path.cwd()
        self.world = None
        if config.sim is not None:
            from app.sim_world import SimWorld

            self.world = SimWorld(
                config.sim.seed,
                config.sim.tool_radius_m,
                config.sim.cluttered,
                config.sim.clean_tolerance_mm2 * 1e-6,
            )
        self.robot = make_robot(config.robot)
        self.tool = make_tool(config.tool)
        if hasattr(self.robot, "tool_state_source"):
            # the sim robot logs the tool's real state: a pass with the tool off cuts nothing
            self.robot.tool_state_source = lambda: self.tool.running
        self.tcp_from_flange = invert(pose_to_matrix(config.robot.tcp_offset))
        self.fixed_camera = self._camera(config.cameras.fixed, "fixed", base_dir)
        self.wrist_camera = self._camera(config.cameras.wrist, "wrist", base_dir)
        self.segmenter = self._segmenter(base_dir)
        self.locator = _locator
        self._pass_mark = 0

    # ------------------------------------------------------------------ building
    def _camera(self, cfg: CameraConfig, role: str, base_dir: Path) -> Camera:
        model = _camera_model(cfg, role, base_dir)
        if isinstance(cfg, SimCameraConfig):
            assert self.world is not None
            if role == "fixed":
                pose = lambda: model.base_from_camera  # noqa: E731
            else:
                pose = lambda: self.robot.state().base_from_flange @ model.flange_from_camera  # noqa: E731
            seed = (self.config.sim.seed if self.config.sim else 0) * 2 + (role == "wrist")
            return SimCamera(model, self.world.current_scene, pose, seed, cfg.jpeg_quality)
        if isinstance(cfg, OpenCVCameraConfig):
            return OpenCVCamera(model, cfg.source, cfg.timeout_s)
        if isinstance(cfg, ReplayCameraConfig):
            return ReplayCamera(model, _resolve(cfg.folder, base_dir), cfg.loop)
        raise InputError(f"cameras.{role}.type: unknown camera type {cfg.type!r}")

    def _segmenter(self, base_dir: Path) -> Any:
        if self.config.segmenter.type == "oracle":
            if not isinstance(self.wrist_camera, SimCamera):
                raise InputError("segmenter.type: 'oracle' needs the simulated wrist camera")
            return OracleSegmenter(self.wrist_camera)
        from models.seam.infer import SeamSegmenter

        weights = _resolve(self.config.segmenter.weights, base_dir)
        if not weights.is_file():
            raise InputError(f"segmenter.weights: file not found: {weights}")
        return SeamSegmenter.load(weights, device=self.config.segmenter.device)

    def settings(self) -> CycleSettings:
        c = self.config.cycle
        return CycleSettings(
            max_passes=c.max_passes,
            min_locate_confidence=c.min_locate_confidence,
            min_seam_score=(
                c.min_seam_score
                if c.min_seam_score is not None
                else float(getattr(self.segmenter, "score_threshold", 0.5))
            ),
            min_leftover_score=c.min_leftover_score,
            min_side_flash_m2=c.min_side_flash_m2,
            swept_half_width_m=c.swept_half_width_m,
            view_height_m=c.view_height_m,
            seam_look_frames=c.seam_look_frames,
            max_direction_error_rad=float(np.deg2rad(c.max_direction_error_deg)),
            reaim_max_m=c.reaim_max_m,
            approach_joint_speed=c.approach_joint_speed_rad_s,
        )

    def tasks(self, frame_ids: list[int] | None = None) -> Iterator[CornerTask]:
        """The corners to clean: the config's tasks, or each simulated frame's four corners
        (all frames, or those in ``frame_ids``)."""
        if self.config.sim is None:
            for t in self.config.tasks:
                yield CornerTask(t.frame_id, t.corner_index, t.profile_height_m, t.profile_width_m)
            return
        assert self.world is not None
        ids = range(self.config.sim.frames) if frame_ids is None else frame_ids
        for frame_id in ids:
            scene = self.world.load_frame(frame_id)
            for corner in range(4):
                yield CornerTask(frame_id, corner, scene.profile_height, scene.profile_width)

    # ------------------------------------------------------------------ lifecycle
    @contextlib.contextmanager
    def connected(self) -> Iterator[Station]:
        devices = [self.robot, self.tool, self.fixed_camera, self.wrist_camera]
        opened = []
        try:
            for device in devices:
                device.connect()
                opened.append(device)
            yield self
        finally:
            with contextlib.suppress(Exception):
                self.tool.disable()
            for device in reversed(opened):
                with contextlib.suppress(Exception):
                    device.disconnect()

    # ------------------------------------------------------------------ cycle hooks
    def present(self, task: CornerTask) -> None:
        if self.world is not None:
            self.world.present(task.frame_id, task.corner_index)
            # camera noise seeded per corner: the same run gives the same images in any order
            seed = self.config.sim.seed if self.config.sim else 0
            for k, camera in enumerate((self.fixed_camera, self.wrist_camera)):
                if isinstance(camera, SimCamera):
                    camera.reseed([seed, task.frame_id, task.corner_index, k])
        log = getattr(self.robot, "trajectory", None)
        self._pass_mark = log.mark() if log is not None else 0

    def plan_cleaning(self, centerline_base: Array, task: CornerTask) -> Any:
        from app.planning.planner import plan
        from calibration.se3 import rotvec_to_matrix

        c = self.config.cleaning
        # The wrist's heading now, at the look: "hold" keeps it (no wrist turn between look and
        # cut); otherwise the cut runs the way round that keeps the heading nearest to it.
        tcp_x = rotvec_to_matrix(self.robot.state().tcp_pose[3:])[:, 0]
        if c.heading != "hold" and np.dot(centerline_base[-1] - centerline_base[0], tcp_x) < 0:
            centerline_base = centerline_base[::-1]
        # The top face is flat and level: its normal is the base z axis.
        return plan(centerline_base, (0.0, 0.0, 1.0), planner_config(c, tcp_x))

    def after_pass(self, task: CornerTask, toolpath: Any) -> tuple[Array, NDArray[np.int64]]:
        """Tool-tip points that cut during the pass, with the waypoint each was running to. On
        the sim station they come from the robot's executed-trajectory log and cut the simulated
        flash; a real station reports the planned tool-on waypoints (what the controller was
        told to follow)."""
        log = getattr(self.robot, "trajectory", None)
        if self.world is None or log is None:
            on = np.asarray(toolpath.tool_on, dtype=bool)
            points = np.asarray(toolpath.positions[on], dtype=np.float64)
            return points, np.nonzero(on)[0].astype(np.int64)
        samples = log.since(self._pass_mark)
        self._pass_mark = log.mark()
        tip = samples.tcp_positions[samples.tool_on]
        if len(tip):
            self.world.cut(tip)
        return tip, samples.waypoint[samples.tool_on]

    def truth(self, task: CornerTask, executed: list[ExecutedPass]) -> dict[str, Any]:
        if self.world is None:
            return {}
        return self.world.truth(task.corner_index, executed)


def planner_config(c: CleaningConfig, tcp_x: Array) -> Any:
    """The planner's settings for a cleaning pass; ``tcp_x`` is the wrist's heading at the look
    (kept by the "hold" heading)."""
    from app.planning.config import PlannerConfig

    return PlannerConfig(
        spacing_m=c.spacing_m,
        noise_m=c.centerline_noise_m,
        dp_tolerance_m=c.path_tolerance_m,
        lead_in_m=c.lead_in_m,
        lead_out_m=c.lead_out_m,
        lead_angle_rad=float(np.deg2rad(c.lead_angle_deg)),
        tilt_angle_rad=float(np.deg2rad(c.tilt_angle_deg)),
        pass_depths_m=tuple(c.pass_depths_m),
        speed_mps=c.speed_m_s,
        accel_mps2=c.accel_m_s2,
        approach_height_m=c.approach_height_m,
        heading=c.heading,
        hold_axis=(float(tcp_x[0]), float(tcp_x[1]), float(tcp_x[2])),
    )


@dataclass(frozen=True)
class OracleDetection:
    mask: NDArray[np.bool_]
    score: float
    box: tuple[float, float, float, float]


class OracleSegmenter:
    """The sim wrist camera's true seam mask for its last frame (any corner's flash in view)."""

    def __init__(self, camera: SimCamera) -> None:
        self.camera = camera

    def predict(self, image: NDArray[np.uint8]) -> list[OracleDetection]:
        mask = self.camera.last_extras.get("seam_mask")
        if mask is None or not np.any(mask):
            return []
        seam = np.asarray(mask) > 0
        vs, us = np.nonzero(seam)
        box = (float(us.min()), float(vs.min()), float(us.max() + 1), float(vs.max() + 1))
        return [OracleDetection(seam, 1.0, box)]


def _locator(image: NDArray[np.uint8], camera: CameraModel, plane_z: float) -> Any:
    from app.vision.corner_locator import locate_corner

    return locate_corner(image, camera, plane_z)
