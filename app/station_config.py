"""The station config (``seampath run --config``): which cameras, robot, tool and models.

Backends are chosen by ``type:`` through the explicit unions below; unknown keys are errors.
The simulated station is ``configs/station_sim.yaml``; the real one's template is
``configs/station_ur5e.yaml``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal

from pydantic import Field, model_validator

from app.config import Config
from app.robots.config import RobotConfig
from app.tools.config import ToolConfig


class SimCameraConfig(Config):
    """A camera rendered from the scene model. Without ``camera_file`` the station's nominal
    camera (datasets.synthetic.cameras) is used."""

    type: Literal["sim"] = "sim"
    camera_file: Path | None = None
    # Re-encode each frame as JPEG of this quality, as a GigE camera with compression would.
    jpeg_quality: int | None = Field(None, ge=10, le=100)


class OpenCVCameraConfig(Config):
    type: Literal["opencv"] = "opencv"
    source: int | str  # device index, /dev/videoN, or a stream URL
    camera_file: Path
    timeout_s: float = Field(2.0, gt=0)


class ReplayCameraConfig(Config):
    type: Literal["replay"] = "replay"
    folder: Path
    camera_file: Path
    loop: bool = False


CameraConfig = Annotated[
    SimCameraConfig | OpenCVCameraConfig | ReplayCameraConfig, Field(discriminator="type")
]


class CamerasConfig(Config):
    fixed: CameraConfig
    wrist: CameraConfig


class SegmenterConfig(Config):
    """``maskrcnn``: the trained seam model. ``oracle`` (sim only): the renderer's true seam
    mask, to measure everything downstream of segmentation on its own."""

    type: Literal["maskrcnn", "oracle"] = "maskrcnn"
    weights: Path = Path("models/weights/seam.pt")
    device: Literal["auto", "cpu", "cuda"] = "cpu"


class CycleConfig(Config):
    max_passes: int = Field(3, ge=1, le=10)
    # Below these the corner is flagged for a person instead of cut.
    min_locate_confidence: float = Field(0.3, ge=0, le=1)
    # null: the seam model's own operating threshold (score_threshold in its manifest, chosen
    # on a tuning set); the oracle segmenter's masks score 1
    min_seam_score: float | None = Field(None, ge=0, le=1)
    # After a pass, pieces the segmenter finds along the located seam line itself (the
    # refiner's look along it, mean probability) at or above this are flash left; null: off.
    min_leftover_score: float | None = Field(None, ge=0, le=1)
    # On the look that finds the seam, flash farther than half a cut's lane from its
    # centerline, at least this much (m^2), gets cuts beside the seam cut; null: off.
    min_side_flash_m2: float | None = Field(None, ge=0)
    # After a pass, a detection lying (90 % of it) within this distance (m) of where the tool
    # has already cut is the cut's own trace, not flash, and is not cut again: the tool's
    # cutting radius; null: off.
    swept_half_width_m: float | None = Field(None, gt=0, le=0.02)
    # Frames averaged on the first look, the one whose seam becomes the cut: the scene and the
    # robot are still, so the camera's noise falls by sqrt(n) and a faint seam (white flash on
    # a white profile) is segmented from more than one noise draw. 1: a single frame.
    seam_look_frames: int = Field(1, ge=1, le=8)
    # Wrist camera height above the top face while inspecting (m): 0.25 m is ~0.28 mm/px.
    view_height_m: float = Field(0.25, gt=0.05, lt=0.6)
    max_direction_error_deg: float = Field(20.0, gt=0, le=90)
    # A first look whose only seam lies parallel to the located one just beside the corridor
    # (8 mm), at most this far off (m), moves the wrist camera above it for one more look:
    # the close-up shows where the seam runs better than the fixed camera; null: off.
    reaim_max_m: float | None = Field(0.016, gt=0.008, le=0.05)
    approach_joint_speed_rad_s: float = Field(1.0, gt=0, le=3.14)


class CleaningConfig(Config):
    """The cleaning pass the planner builds from a seam centerline (SI units)."""

    speed_m_s: float = Field(0.03, gt=0, le=0.25)
    accel_m_s2: float = Field(0.5, gt=0)
    spacing_m: float = Field(0.002, gt=0)
    lead_in_m: float = Field(0.006, ge=0)
    lead_out_m: float = Field(0.006, ge=0)
    # One pass per depth below the top face (m): [0.0] shaves the flash off flush.
    pass_depths_m: list[float] = Field(default_factory=lambda: [0.0], min_length=1)
    approach_height_m: float = Field(0.03, gt=0)
    # The vision centerline's noise (1 sigma, m): the planner's smoothing spline may pass this
    # far from each point. A mask edge is quantised to a pixel (sigma 0.29 px per edge, 0.2 px
    # for their mid-line); at 0.28 mm/px that is ~0.05 mm. A larger value lets the spline cut
    # through the seam's real waviness (0.2 mm: path RMS 0.2-0.3 mm on the oracle masks).
    centerline_noise_m: float = Field(0.00005, gt=0, le=0.002)
    # Waypoints (and blends) stay this close to the smoothed centerline (m).
    path_tolerance_m: float = Field(0.00005, gt=0, le=0.002)
    lead_angle_deg: float = 0.0
    tilt_angle_deg: float = 0.0
    # "hold": the round cleaning spindle keeps the wrist's heading from the look (no wrist
    # turn at all); "chord": one heading along the miter; "travel": it turns with the path
    # (a blade facing the cut).
    heading: Literal["travel", "chord", "hold"] = "hold"


class TaskConfig(Config):
    """A corner to clean on the real station: the order says the profile it is."""

    frame_id: int = 0
    corner_index: int = Field(0, ge=0, le=3)
    profile_height_m: float = Field(gt=0.02, lt=0.3)
    profile_width_m: float = Field(gt=0.02, lt=0.3)


class SimWorldConfig(Config):
    frames: int = Field(20, ge=1, le=1000)
    seed: int = 0
    # Radius of the cleaning tool's cut in the simulated flash (m).
    tool_radius_m: float = Field(0.0035, gt=0, le=0.02)
    cluttered: bool | None = None
    # Frames are independent worlds: run this many side by side (one per core).
    workers: int = Field(1, ge=1, le=16)
    # A corner counts as clean when less flash than this is left (mm^2): 0.3 mm^2 is under
    # 2x2 wrist-camera pixels at the working height, too small for any camera to find.
    clean_tolerance_mm2: float = Field(0.3, ge=0)


class StationConfig(Config):
    name: str = "station"
    cameras: CamerasConfig
    robot: RobotConfig
    tool: ToolConfig
    segmenter: SegmenterConfig = SegmenterConfig()
    cycle: CycleConfig = CycleConfig()
    cleaning: CleaningConfig = CleaningConfig()
    sim: SimWorldConfig | None = None
    tasks: list[TaskConfig] = Field(default_factory=list)

    @model_validator(mode="after")
    def _sim_or_tasks(self) -> StationConfig:
        uses_sim = any(
            getattr(c, "type", "") == "sim" for c in (self.cameras.fixed, self.cameras.wrist)
        )
        if uses_sim and self.sim is None:
            raise ValueError("sim cameras need a 'sim:' section (the simulated world)")
        if self.sim is None and not self.tasks:
            raise ValueError("a real station needs 'tasks:' (the corners to clean)")
        return self
