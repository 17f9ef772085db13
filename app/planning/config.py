"""Planner settings. SI units: metres, radians, seconds."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any


@dataclass(frozen=True)
class PlannerConfig:
    """How a centerline becomes a toolpath.

    Tool orientation: the TCP z axis points into the surface (along minus the surface normal)
    and the TCP x axis along the travel direction, before the two angles are applied:
    ``lead_angle_rad`` rotates the tool about its y axis (positive: the tool axis leans so the
    tip points ahead, along the travel direction), ``tilt_angle_rad`` about its x axis (the
    travel direction; right-hand rule).
    """

    spacing_m: float = 0.005  # longest move between cutting waypoints
    noise_m: float = 0.0002  # input point noise (1 sigma): sets the B-spline smoothing factor
    dp_tolerance_m: float = 0.0002  # Douglas-Peucker: the waypoints stay this close to the curve
    lead_in_m: float = 0.004  # the cut starts this far before the seam, along its tangent
    lead_out_m: float = 0.004  # ... and ends this far past it
    lead_angle_rad: float = 0.0
    tilt_angle_rad: float = 0.0
    # one pass per depth, in order; depth is along minus the surface normal (into the part).
    # The 3D bead workflow passes its per-layer depths here.
    pass_depths_m: tuple[float, ...] = (0.0,)
    speed_mps: float = 0.02  # cutting speed where the path is straight
    accel_mps2: float = 0.5
    max_lateral_accel_mps2: float = 0.05  # curvature limit: v <= sqrt(a_lat / curvature)
    min_speed_mps: float = 0.002
    transit_speed_mps: float = 0.1  # moves with the tool off
    transit_accel_mps2: float = 0.8
    approach_speed_mps: float = 0.03  # the last move down onto the start point
    approach_height_m: float = 0.02  # above the start and end, along the surface normal
    max_blend_m: float = 0.002
    # the corner a blend cuts off stays within this (None: dp_tolerance_m)
    blend_deviation_m: float | None = None
    min_length_m: float = 0.001  # a shorter path is degenerate
    # "travel": the tool's x axis follows the local travel direction (a blade that must face
    # the cut). "chord": it stays along the path's overall direction, first to last point,
    # so a wavy seam under a round spindle does not make the wrist spin back and forth.
    # "hold": the x axis stays along ``hold_axis`` (made perpendicular to the normal): a round
    # spindle keeps the wrist where it already is, whichever way the seam runs.
    heading: str = "travel"
    hold_axis: tuple[float, float, float] | None = None
    extra: dict[str, Any] = field(default_factory=dict)  # carried into the toolpath metadata

    def __post_init__(self) -> None:
        positive = (
            "spacing_m",
            "noise_m",
            "dp_tolerance_m",
            "speed_mps",
            "accel_mps2",
            "max_lateral_accel_mps2",
            "min_speed_mps",
            "transit_speed_mps",
            "transit_accel_mps2",
            "approach_speed_mps",
            "min_length_m",
        )
        for name in positive:
            value = getattr(self, name)
            if not (value > 0 and value < float("inf")):
                raise ValueError(f"PlannerConfig.{name}: expected a positive number, got {value}")
        for name in ("lead_in_m", "lead_out_m", "approach_height_m", "max_blend_m"):
            value = getattr(self, name)
            if not (value >= 0 and value < float("inf")):
                raise ValueError(f"PlannerConfig.{name}: expected >= 0, got {value}")
        if self.heading not in ("travel", "chord", "hold"):
            raise ValueError(
                f"PlannerConfig.heading: expected 'travel', 'chord' or 'hold', got {self.heading!r}"
            )
        if self.heading == "hold" and self.hold_axis is None:
            raise ValueError("PlannerConfig.hold_axis: required with heading 'hold'")
        if not self.pass_depths_m:
            raise ValueError("PlannerConfig.pass_depths_m: expected at least one depth, got none")
        for angle in ("lead_angle_rad", "tilt_angle_rad"):
            value = getattr(self, angle)
            if not abs(value) < 1.2:
                raise ValueError(f"PlannerConfig.{angle}: expected |angle| < 1.2 rad, got {value}")
        if self.min_speed_mps > self.speed_mps:
            raise ValueError(
                f"PlannerConfig.min_speed_mps: expected <= speed_mps ({self.speed_mps}), "
                f"got {self.min_speed_mps}"
            )

    @property
    def blend_deviation(self) -> float:
        return self.dp_tolerance_m if self.blend_deviation_m is None else self.blend_deviation_m

    def to_dict(self) -> dict[str, Any]:
        out = asdict(self)
        out["pass_depths_m"] = list(self.pass_depths_m)
        return out
