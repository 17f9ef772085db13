"""From labelled bead points to the bead's centerline, height and grinding passes.

bead labels → chart image → morphology + skeleton → ordered path → B-spline → centre refined
across the bead → heights along it → path projected onto the fitted part surface (3D, cloud
frame) → Douglas–Peucker → grinding layers (≤ 0.5 mm per pass) → tool poses from the surface
normals → the shared planner's toolpath and URScript (app.planning), validated before any use.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from app.bead.geometry import CloudGeometry
from app.bead.height import (
    cap_trim,
    grinding_layers,
    measure_profile,
    smooth_series,
    tangents_2d,
)
from app.bead.skeleton import centerline_chart, douglas_peucker, smooth_route
from app.errors import NothingFoundError

Array = NDArray[np.float64]

STEP_M = 0.5e-3  # centerline sampling
MIN_BEAD_POINTS = 30
MIN_LENGTH_M = 3e-3


@dataclass(frozen=True)
class PlanSettings:
    max_cut_m: float = 0.5e-3  # material removed per grinding pass
    dp_tolerance_m: float = 0.1e-3  # Douglas–Peucker tolerance of the pass waypoints
    speed_mps: float = 0.01  # grinding feed
    approach_height_m: float = 0.02


@dataclass
class BeadPlan:
    centerline_m: Array  # (K, 3) on the part surface, ordered, cloud frame
    height_m: Array  # (K,)
    width_m: Array  # (K,)
    normals: Array  # (K, 3) part surface normals (towards the bead side)
    chart_path: Array  # (K, 2)
    passes: list[dict[str, Any]] = field(default_factory=list)
    toolpath: Any = None  # app.planning.toolpath.Toolpath or None
    notes: list[str] = field(default_factory=list)

    @property
    def length_m(self) -> float:
        return float(np.linalg.norm(np.diff(self.centerline_m, axis=0), axis=1).sum())


PLAN_MAX_POINTS = 45_000


def thin_for_planning(points: Array, max_points: int = PLAN_MAX_POINTS) -> Array:
    """Voxel-filter a dense cloud to at most ``max_points`` voxel means for planning.

    The plan needs the bead's shape at ~0.5 mm, not every sensor sample; averaging voxels
    also lowers the noise. Starts at 0.3 mm voxels and grows them by 20 % until it fits.
    """
    from app.bead.preprocess import voxel_grid_filter

    if len(points) <= max_points:
        return points
    voxel = 0.3e-3
    while True:
        means, _ = voxel_grid_filter(points, voxel)
        if len(means) <= max_points:
            return means
        voxel *= 1.2


def bead_mask_image(geom: CloudGeometry, labels: NDArray[np.uint8]) -> NDArray[np.bool_]:
    """Chart pixels where most (non-outlier) points are bead."""
    keep = ~geom.outlier
    uv = geom.uvw[keep, :2]
    s, c = geom.raster.paint(uv, labels[keep].astype(np.float64))
    bead = (c > 0) & (s > 0.5 * c)
    # Where the scanner saw nothing (a hole, dropouts) the bead may go on underneath: pixels
    # without data inside the part's footprint join the bead they touch, so a hole across
    # the bead does not cut it in two. Empty regions touching no bead are dropped later.
    from scipy import ndimage

    # Pixels the sampling merely skipped (0.5 mm pixels, ~0.5 mm spacing) are closed first.
    empty = ~ndimage.binary_closing(c > 0, structure=np.ones((3, 3)), iterations=2)
    footprint = ndimage.binary_fill_holes(ndimage.binary_closing(~empty, iterations=3))
    gaps = empty & footprint
    lab, n = ndimage.label(gaps)
    if n:
        touching = np.unique(lab[ndimage.binary_dilation(bead, iterations=2) & gaps])
        bead = bead | np.isin(lab, touching[touching > 0])
    return np.asarray(bead)


def _part_beyond_ends(geom: CloudGeometry, path: Array, prof: Any) -> tuple[bool, bool]:
    """Whether the part's surface goes on past each end of the bead (so the end is a cap).

    Probed along the path's tangent from its last measured station, 1 to 2 half-widths out
    (a round cap reaches one half-width past the centerline's end): where the scanner saw
    the part there, the bead ended on it; where it saw nothing, the bead ran off the cloud.
    """
    from scipy import ndimage

    measured = np.flatnonzero(prof.support > 0)
    hw = prof.half_width[np.isfinite(prof.half_width)]
    if len(measured) < 2 or len(hw) == 0:
        return False, False
    r = float(np.median(hw))
    seen = ndimage.maximum_filter(geom.counts > 0, size=3)  # dropouts are not edges
    t = tangents_2d(path)
    out = []
    for i, sign in ((int(measured[0]), -1.0), (int(measured[-1]), 1.0)):
        ds = np.linspace(1.0, 2.0, 5)[:, None] * r
        probe = path[i] + sign * t[i] * ds
        inside = (probe >= geom.raster.lo).all(1) & (
            probe < geom.raster.lo + geom.raster.px * np.array(geom.raster.shape)
        ).all(1)
        hits = inside & geom.raster.lookup(seen, probe)
        out.append(bool(hits.mean() >= 0.6))
    return out[0], out[1]


def trace_bead(geom: CloudGeometry, labels: NDArray[np.uint8]) -> BeadPlan:
    """Centerline on the part surface and height along it, from per-point labels."""
    bead = (labels == 1) & ~geom.outlier
    if int(bead.sum()) < MIN_BEAD_POINTS:
        raise NothingFoundError(f"no bead found: {int(bead.sum())} bead points")
    mask = bead_mask_image(geom, labels)
    path = centerline_chart(mask, geom.raster, step=STEP_M)
    keep = ~geom.outlier
    uv, res, is_bead = geom.uvw[keep, :2], geom.residual[keep], bead[keep]
    for _ in range(1):  # centre the path on the bead's cross-sections, then measure again
        prof = measure_profile(path, uv, res, is_bead)
        if not np.isfinite(prof.offset).any():
            raise NothingFoundError("no bead found: no cross-section along the traced path")
        off = smooth_series(prof.offset, STEP_M, sigma_m=1.5e-3)
        t = tangents_2d(path)
        path = smooth_route(
            path + np.column_stack([-t[:, 1], t[:, 0]]) * off[:, None], 0.1e-3, STEP_M
        )
    # Ends that run on through a scanner hole are not bead: start and stop where bead points
    # are (the bridging of holes is for the middle of the path).
    from scipy.spatial import cKDTree

    near, _ = cKDTree(uv[is_bead]).query(path)
    on = np.flatnonzero(near < 1.0e-3)
    if len(on) < 2:
        raise NothingFoundError("no bead found: the traced path runs beside the bead points")
    path = path[on[0] : on[-1] + 1]
    prof = measure_profile(path, uv, res, is_bead)
    measured = prof.support > 0
    if measured.sum() < 2:
        raise NothingFoundError("no bead found: too few measurable cross-sections")
    # Stations at the very ends with no bead points around them are not bead, nor those in
    # the bead's rounded end caps (see cap_trim): drop them.
    first, last = cap_trim(
        prof.half_width, prof.support, STEP_M, capped=_part_beyond_ends(geom, path, prof)
    )
    idx = np.flatnonzero(measured[first : last + 1]) + first
    if len(idx) < 2:
        raise NothingFoundError("no bead found: too few measurable cross-sections")
    sl = slice(int(idx[0]), int(idx[-1]) + 1)
    path = path[sl]
    height = np.clip(smooth_series(prof.height[sl], STEP_M), 0, None)
    width = 2 * smooth_series(prof.half_width[sl], STEP_M)
    model = geom.model
    centre = model.surface_points(path)
    normals = model.normals(path)
    plan = BeadPlan(
        centerline_m=centre, height_m=height, width_m=width, normals=normals, chart_path=path
    )
    if plan.length_m < MIN_LENGTH_M:
        raise NothingFoundError(f"no bead found: traced path is {plan.length_m * 1e3:.1f} mm long")
    return plan


def pass_geometry(plan: BeadPlan, settings: PlanSettings) -> list[dict[str, Any]]:
    """Grinding layers: per pass, Douglas–Peucker waypoints offset along the surface normal."""
    layers = grinding_layers(plan.height_m, settings.max_cut_m)
    passes = []
    for k, off in enumerate(layers):
        pts = plan.centerline_m + plan.normals * off[:, None]
        keep = douglas_peucker(pts, settings.dp_tolerance_m)
        passes.append(
            {
                "index": k,
                "leaves_m": float(off.max()),
                "points_m": pts[keep],
                "normals": plan.normals[keep],
                "station_index": keep,
            }
        )
    return passes


def grinding_toolpath(plan: BeadPlan, settings: PlanSettings) -> Any:
    """All grinding passes as one Toolpath from the shared planner (app.planning.plan).

    The planner takes one depth per pass along a given path; a bead's layers follow its
    height instead (a pass never goes below the part surface), so each layer is planned on
    its own offset path — the centerline lifted along the surface normal by what that pass
    leaves — and the passes are joined in order, each with its approach and retreat.
    """
    from app.planning.config import PlannerConfig
    from app.planning.planner import plan as plan_path
    from app.planning.toolpath import Toolpath
    from app.planning.validate import require_valid_geometry

    cfg = PlannerConfig(
        spacing_m=5e-3,
        noise_m=0.05e-3,
        dp_tolerance_m=settings.dp_tolerance_m,
        lead_in_m=3e-3,
        lead_out_m=3e-3,
        speed_mps=settings.speed_mps,
        min_speed_mps=min(0.002, settings.speed_mps),
        approach_height_m=settings.approach_height_m,
        max_blend_m=1e-3,
        pass_depths_m=(0.0,),
    )
    parts = []
    layers = grinding_layers(plan.height_m, settings.max_cut_m)
    for k, off in enumerate(layers):
        pts = plan.centerline_m + plan.normals * off[:, None]
        tp = plan_path(pts, plan.normals, cfg)
        parts.append((k, tp))
    pass_index = np.concatenate([np.where(tp.pass_index >= 0, k, -1) for k, tp in parts]).astype(
        np.int64
    )
    toolpath = Toolpath(
        poses=np.concatenate([tp.poses for _, tp in parts]),
        speeds=np.concatenate([tp.speeds for _, tp in parts]),
        accelerations=np.concatenate([tp.accelerations for _, tp in parts]),
        blend_radii=np.concatenate([tp.blend_radii for _, tp in parts]),
        tool_on=np.concatenate([tp.tool_on for _, tp in parts]),
        pass_index=pass_index,
        metadata={
            "planner": "app.planning.plan per grinding layer",
            "passes": len(parts),
            "max_cut_m": settings.max_cut_m,
            "leaves_m": [float(off.max()) for off in layers],
            "length_m": plan.length_m,
            "config": cfg.to_dict(),
        },
    )
    require_valid_geometry(toolpath)
    return toolpath


def robot_check(toolpath: Any) -> dict[str, Any]:
    """The robot layer's validation (UR5e IK, limits) of the toolpath, as a summary.

    The cloud's frame is the robot base frame only when the camera's cloud was transformed
    into it; a cloud in a camera or scanner frame can fail here without the plan being wrong,
    so this reports and does not stop the plan.
    """
    from app.robots.config import SimRobotConfig
    from app.robots.ur5e import UR5eKinematics
    from app.robots.validation import validate_toolpath

    robot = SimRobotConfig()
    kin = UR5eKinematics(tcp_offset=tuple(robot.tcp_offset))
    report = validate_toolpath(toolpath, kin, robot.limits, robot.home_q, max_errors=5)
    return {
        "ok": bool(report.ok),
        "errors": [str(e) for e in report.errors][:5],
        "estimated_duration_s": float(report.estimated_duration_s)
        if np.isfinite(report.estimated_duration_s)
        else None,
    }
