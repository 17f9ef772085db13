"""The shared planner: ordered 3D points and surface normals -> a validated ``Toolpath``.

Steps (each in its own module): check the input (curve.as_points, curve.check_simple) ->
cubic B-spline smoothing from the noise level (curve.smooth) -> Douglas-Peucker within the
tolerance (curve.douglas_peucker) -> segments split uniformly to at most ``spacing_m``
(curve.subdivide) -> lead-in and lead-out along the end tangents -> tool frames from the
surface normal and the travel direction (orientation.tool_frames) -> one pass per depth ->
blends by UR's rule, no larger than the allowed corner deviation -> speed per move, limited by
curvature -> approach and retreat moves with the tool off -> validate_geometry.

Used by the window-seam cycle (a planar seam on the profile's top face, one normal) and by the
3D bead workflow (a path on a curved part, a normal per point, several depths).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from app.errors import InputError
from app.planning.config import PlannerConfig
from app.planning.curve import (
    Smoothed,
    as_points,
    check_simple,
    douglas_peucker,
    smooth,
    subdivide,
)
from app.planning.orientation import rotvecs, tool_frames
from app.planning.toolpath import Toolpath
from app.planning.validate import require_valid_geometry

Array = NDArray[np.float64]

_MIN_MOVE_M = 1e-5  # a lead or approach shorter than this is left out (not a move)


def _normals_at(normals: ArrayLike, n_input: int, input_s: Array, stations: Array) -> Array:
    """Unit surface normals (M, 3) at the waypoint stations, from one normal or one per point."""
    nrm = np.asarray(normals, dtype=np.float64)
    if nrm.shape == (3,):
        nrm = np.broadcast_to(nrm, (n_input, 3))
    if nrm.shape != (n_input, 3):
        raise InputError(
            f"normals: expected (3,) or ({n_input}, 3) to match the points, got {nrm.shape}"
        )
    length = np.linalg.norm(nrm, axis=1)
    if not np.all(np.isfinite(nrm)) or np.any(length < 1e-9):
        raise InputError("normals: expected finite, non-zero surface normals")
    unit = nrm / length[:, None]
    if n_input > 1 and np.any(np.einsum("ij,ij->i", unit[1:], unit[:-1]) < 0):
        raise InputError("normals: expected consistently oriented normals, got a flip")
    out = np.stack([np.interp(stations, input_s, unit[:, k]) for k in range(3)], axis=1)
    out /= np.linalg.norm(out, axis=1, keepdims=True)
    return out


def _blend_radii(positions: Array, config: PlannerConfig) -> Array:
    """Radii for a run of cutting waypoints (0 at its ends).

    r_i = min(max_blend, 0.45 * shorter adjacent segment, deviation limit): 0.45 rather than
    0.5 keeps a margin under UR's rule r_i <= half the shorter segment, which also gives
    r_i + r_{i+1} <= segment. A blend of radius r at a turn of angle phi cuts the corner by
    about r * sin(phi / 2) / 2 (parabolic blend), so r <= 2 * deviation / sin(phi / 2).
    """
    n = len(positions)
    r = np.zeros(n)
    if n < 3:
        return r
    d = np.diff(positions, axis=0)
    seg = np.linalg.norm(d, axis=1)
    u = d / seg[:, None]
    cos_turn = np.clip(np.einsum("ij,ij->i", u[1:], u[:-1]), -1.0, 1.0)
    half_turn = np.arccos(cos_turn) / 2
    with np.errstate(divide="ignore"):
        dev_limit = np.where(
            half_turn > 1e-9, 2 * config.blend_deviation / np.sin(half_turn), np.inf
        )
    r[1:-1] = np.minimum.reduce(
        [np.full(n - 2, config.max_blend_m), 0.45 * np.minimum(seg[:-1], seg[1:]), dev_limit]
    )
    return r


def _speeds(curve: Smoothed, stations: Array, config: PlannerConfig) -> Array:
    """Speed of the move into each waypoint: the cutting speed, lowered where the path bends
    so the lateral acceleration v^2 * curvature stays under the limit (over the move)."""
    v = np.full(len(stations), config.speed_mps)
    idx = np.searchsorted(curve.s, stations)
    for i in range(1, len(stations)):
        lo, hi = sorted((int(idx[i - 1]), int(idx[i])))
        kappa = float(curve.curvature[max(lo - 1, 0) : hi + 2].max())
        if kappa > 1e-9:
            v[i] = min(config.speed_mps, np.sqrt(config.max_lateral_accel_mps2 / kappa))
    out: Array = np.clip(v, config.min_speed_mps, config.speed_mps)
    return out


def cutting_waypoints(
    points_m: ArrayLike, normals: ArrayLike, config: PlannerConfig
) -> tuple[Array, Array, Array, Array, Smoothed]:
    """The cut of one pass at depth 0: positions (M, 3), surface normals (M, 3), stations
    (arc length on the smoothed curve; the lead-in's is negative, the lead-out's past the
    end), speeds (M,), and the smoothed curve."""
    raw = np.asarray(points_m, dtype=np.float64)
    p = as_points(raw, "points")
    if len(p) < 2:
        raise InputError("points: expected at least 2 distinct points, got 1")
    total = float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())
    if total < config.min_length_m:
        raise InputError(
            f"points: expected a path at least {config.min_length_m} m long, got {total:.2e} m"
        )
    # normals follow the de-duplicated points
    nrm = np.asarray(normals, dtype=np.float64)
    if nrm.ndim == 2 and raw.ndim == 2 and nrm.shape[0] == raw.shape[0] and len(p) != len(raw):
        step = np.linalg.norm(np.diff(raw, axis=0), axis=1)
        nrm = nrm[np.concatenate([[True], step > 1e-9])]
    dense_step = min(config.spacing_m, config.dp_tolerance_m) / 4
    curve = smooth(p, config.noise_m, dense_step)
    # on the smoothed curve: dense noisy input zigzags (and crosses itself) by a noise level,
    # but a path that truly crosses or runs back over itself still does after smoothing
    check_simple(curve.points, "points")
    keep = douglas_peucker(curve.points, config.dp_tolerance_m)
    pos, stations = subdivide(curve.points[keep], curve.s[keep], config.spacing_m)
    input_s = np.interp(curve.input_u, curve.u, curve.s)
    normals_at = _normals_at(nrm, len(p), input_s, np.clip(stations, 0.0, curve.length))
    speeds = _speeds(curve, stations, config)
    # lead-in / lead-out along the end tangents of the smoothed curve
    if config.lead_in_m > _MIN_MOVE_M:
        pos = np.vstack([pos[0] - curve.tangents[0] * config.lead_in_m, pos])
        normals_at = np.vstack([normals_at[:1], normals_at])
        stations = np.concatenate([[-config.lead_in_m], stations])
        speeds = np.concatenate([[speeds[0]], speeds])
    if config.lead_out_m > _MIN_MOVE_M:
        pos = np.vstack([pos, pos[-1] + curve.tangents[-1] * config.lead_out_m])
        normals_at = np.vstack([normals_at, normals_at[-1:]])
        stations = np.concatenate([stations, [curve.length + config.lead_out_m]])
        speeds = np.concatenate([speeds, [speeds[-1]]])
    return pos, normals_at, stations, speeds, curve


def _travel(pos: Array) -> Array:
    """Travel direction at each waypoint: central differences, one-sided at the ends."""
    d = np.gradient(pos, axis=0)
    out: Array = d / np.linalg.norm(d, axis=1, keepdims=True)
    return out


def plan(points_m: ArrayLike, normals: ArrayLike, config: PlannerConfig | None = None) -> Toolpath:
    """Plan the toolpath along ordered points (N, 3) in the base frame (metres).

    ``normals``: the surface's outward normal, one (3,) for a planar seam or one per point
    (N, 3). Returns a Toolpath with, per pass (``config.pass_depths_m``): a transit to
    ``approach_height_m`` above the lead-in start, the move down to it (tool off), the cut
    (tool on), and the retreat up from its end (tool off). Raises InputError for a degenerate
    path (one point, zero length, crossing itself) or bad normals, SafetyError if the result
    fails validate_geometry.
    """
    cfg = config or PlannerConfig()
    pos, nrm, stations, speeds, curve = cutting_waypoints(points_m, normals, cfg)
    if cfg.heading == "hold":
        assert cfg.hold_axis is not None
        travel = np.broadcast_to(np.asarray(cfg.hold_axis, dtype=np.float64), pos.shape).copy()
    elif cfg.heading == "chord":
        chord = pos[-1] - pos[0]
        travel = np.broadcast_to(chord / np.linalg.norm(chord), pos.shape).copy()
    else:
        travel = _travel(pos)
    frames = tool_frames(travel, nrm, cfg.lead_angle_rad, cfg.tilt_angle_rad)
    blends = _blend_radii(pos, cfg)

    all_pos: list[Array] = []
    all_rot: list[Array] = []
    all_v: list[Array] = []
    all_a: list[Array] = []
    all_r: list[Array] = []
    all_on: list[NDArray[np.bool_]] = []
    all_pass: list[NDArray[np.int64]] = []

    def add(
        p: Array, R: Array, v: Array | float, a: float, r: Array | float, on: bool, k: int
    ) -> None:
        m = len(p)
        all_pos.append(p)
        all_rot.append(R)
        all_v.append(np.broadcast_to(np.asarray(v, dtype=np.float64), (m,)).copy())
        all_a.append(np.full(m, a))
        all_r.append(np.broadcast_to(np.asarray(r, dtype=np.float64), (m,)).copy())
        all_on.append(np.full(m, on, dtype=np.bool_))
        all_pass.append(np.full(m, k, dtype=np.int64))

    for k, depth in enumerate(cfg.pass_depths_m):
        cut = pos - nrm * depth
        above_start = cut[:1] + nrm[:1] * (cfg.approach_height_m + depth)
        above_end = cut[-1:] + nrm[-1:] * (cfg.approach_height_m + depth)
        add(above_start, frames[:1], cfg.transit_speed_mps, cfg.transit_accel_mps2, 0.0, False, -1)
        add(cut[:1], frames[:1], cfg.approach_speed_mps, cfg.transit_accel_mps2, 0.0, False, -1)
        add(cut[1:], frames[1:], speeds[1:], cfg.accel_mps2, blends[1:], True, k)
        add(above_end, frames[-1:], cfg.transit_speed_mps, cfg.transit_accel_mps2, 0.0, False, -1)

    positions = np.concatenate(all_pos)
    if cfg.approach_height_m <= _MIN_MOVE_M:
        # without an approach height the transit points coincide with the cut's ends
        keep = np.concatenate([[True], np.linalg.norm(np.diff(positions, axis=0), axis=1) > 1e-9])
    else:
        keep = np.ones(len(positions), dtype=bool)
    rot = rotvecs(np.concatenate(all_rot))
    toolpath = Toolpath(
        poses=np.hstack([positions, rot])[keep],
        speeds=np.concatenate(all_v)[keep],
        accelerations=np.concatenate(all_a)[keep],
        blend_radii=np.concatenate(all_r)[keep],
        tool_on=np.concatenate(all_on)[keep],
        pass_index=np.concatenate(all_pass)[keep],
        metadata={
            "planner": "app.planning.plan",
            "length_m": curve.length,
            "cut_waypoints_per_pass": len(pos),
            "passes": len(cfg.pass_depths_m),
            "pass_depths_m": list(cfg.pass_depths_m),
            "max_curvature_per_m": float(curve.curvature.max()),
            "stations_m": stations.tolist(),
            "config": cfg.to_dict(),
        },
    )
    require_valid_geometry(toolpath)
    return toolpath
