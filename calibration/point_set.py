"""Rigid alignment of point sets: Arun/Umeyama SVD on correspondences, Open3D ICP, and a global
registration for clouds without correspondences.

This is the depth-camera calibration of the bead workflow (METHOD.md): feature points touched
with the calibrated TCP give base-frame points, the same features picked in the camera's cloud
give camera-frame points; the least-squares rigid fit of the pairs (Arun 1987 / Umeyama 1991)
is the first estimate of ``base_from_camera``, and ICP (Besl–McKay) of the camera's cloud of the
part onto a base-frame model of it refines it with every point rather than a handful.

Conventions: every function returns ``target_from_source`` — the 4x4 transform that maps the
source points onto the target points (``target ≈ T @ source``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from app.errors import InputError
from calibration.se3 import make_transform, rotation_angle_between

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Similarity:
    """``target ≈ scale * rotation @ source + translation`` in any dimension."""

    rotation: Array
    translation: Array
    scale: float
    rms: float  # residual of the fit, in the points' units


def umeyama(
    source: ArrayLike, target: ArrayLike, with_scale: bool = False, name: str = "points"
) -> Similarity:
    """Least-squares similarity (or rigid, ``with_scale=False``) fit of paired points (N, d).

    Umeyama's closed form: the SVD of the cross-covariance, with the sign correction that keeps
    a proper rotation (det +1) even when the noise would make the best orthogonal matrix a
    reflection. Raises InputError when there are too few pairs or they are degenerate
    (collinear in 3D), because the rotation is then not determined.
    """
    X = np.asarray(source, dtype=np.float64)
    Y = np.asarray(target, dtype=np.float64)
    if X.ndim != 2 or X.shape != Y.shape:
        raise InputError(
            f"{name}: expected two (N, d) arrays of the same shape, got {X.shape} and {Y.shape}"
        )
    n, d = X.shape
    if n < d:
        raise InputError(f"{name}: expected at least {d} point pairs, got {n}")
    if not (np.all(np.isfinite(X)) and np.all(np.isfinite(Y))):
        raise InputError(f"{name}: expected finite coordinates")
    mx, my = X.mean(axis=0), Y.mean(axis=0)
    Xc, Yc = X - mx, Y - my
    var_x = float(np.mean(np.sum(Xc * Xc, axis=1)))
    cov = Yc.T @ Xc / n
    U, s, Vt = np.linalg.svd(cov)
    # Degenerate when the source spread has rank < d - 1 (all points on a line in 3D): the
    # rotation about that line is then free.
    sx = np.linalg.svd(Xc, compute_uv=False)
    if sx[0] <= 0 or sx[min(d - 2, sx.size - 1)] < 1e-9 * max(1.0, sx[0]):
        raise InputError(f"{name}: the points are collinear or coincident; the rotation is free")
    S = np.eye(d)
    if np.linalg.det(U) * np.linalg.det(Vt) < 0:
        S[-1, -1] = -1.0
    R = U @ S @ Vt
    c = float(np.trace(np.diag(s) @ S) / var_x) if with_scale else 1.0
    t = my - c * R @ mx
    residual = Y - (c * X @ R.T + t)
    rms = float(np.sqrt(np.mean(np.sum(residual**2, axis=1))))
    return Similarity(rotation=R, translation=t, scale=c, rms=rms)


def rigid_fit(source: ArrayLike, target: ArrayLike, name: str = "points") -> tuple[Array, float]:
    """``target_from_source`` (4x4) from paired 3D points, and the fit's RMS residual."""
    fit = umeyama(source, target, with_scale=False, name=name)
    if fit.rotation.shape != (3, 3):
        raise InputError(f"{name}: expected 3D points, got dimension {fit.rotation.shape[0]}")
    return make_transform(fit.rotation, fit.translation), fit.rms


# --- Open3D registration -------------------------------------------------------------------


def to_cloud(points: ArrayLike, normals: ArrayLike | None = None) -> Any:
    """An ``open3d.geometry.PointCloud`` from (N, 3) points (and normals)."""
    import open3d as o3d

    cloud = o3d.geometry.PointCloud()
    cloud.points = o3d.utility.Vector3dVector(np.asarray(points, dtype=np.float64).reshape(-1, 3))
    if normals is not None:
        cloud.normals = o3d.utility.Vector3dVector(
            np.asarray(normals, dtype=np.float64).reshape(-1, 3)
        )
    return cloud


def load_cloud(path: str) -> Any:
    """Read a PCD/PLY/XYZ cloud; InputError when it is missing or empty."""
    import os

    import open3d as o3d

    if not os.path.isfile(path):
        raise InputError(f"{path}: point cloud file not found")
    cloud = o3d.io.read_point_cloud(path)  # type: ignore[arg-type]  # str works; the stub says PathLike
    if len(cloud.points) == 0:
        raise InputError(f"{path}: expected a PCD/PLY point cloud with points, got none")
    return cloud


def _ensure_normals(cloud: Any, radius: float) -> None:
    import open3d as o3d

    if not cloud.has_normals():
        cloud.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=radius, max_nn=30))


def _spacing(cloud: Any) -> float:
    """Median nearest-neighbour distance: sets the scale of every radius below."""
    d = np.asarray(cloud.compute_nearest_neighbor_distance())
    return float(np.median(d)) if d.size else 0.0


@dataclass(frozen=True)
class Registration:
    """Result of aligning a source cloud onto a target cloud."""

    target_from_source: Array
    fitness: float  # share of source points with a target point within the ICP distance
    inlier_rmse: float  # RMS distance of those inliers, in the clouds' units
    method: str  # how the initial estimate was found


def icp(
    source: Any,
    target: Any,
    init: ArrayLike,
    max_distance: float,
    point_to_plane: bool = True,
    iterations: int = 100,
) -> Registration:
    """Open3D ICP from ``init``; point-to-plane when the target has (or gets) normals.

    Point-to-plane converges in a few iterations on surfaces sampled independently in the two
    clouds (no 1:1 correspondences), where point-to-point stalls at about the sampling spacing.
    """
    import open3d as o3d

    reg = o3d.pipelines.registration
    criteria = reg.ICPConvergenceCriteria(
        relative_fitness=1e-9, relative_rmse=1e-9, max_iteration=iterations
    )
    estimation: Any
    if point_to_plane:
        _ensure_normals(target, 3.0 * max_distance)
        estimation = reg.TransformationEstimationPointToPlane()
    else:
        estimation = reg.TransformationEstimationPointToPoint()
    init_m = np.asarray(init, dtype=np.float64).reshape(4, 4)
    result = reg.registration_icp(source, target, max_distance, init_m, estimation, criteria)
    return Registration(
        target_from_source=np.asarray(result.transformation, dtype=np.float64).copy(),
        fitness=float(result.fitness),
        inlier_rmse=float(result.inlier_rmse),
        method="icp",
    )


def _principal_axes_candidates(source: Any, target: Any) -> list[Array]:
    """The four proper rotations that map the source's principal axes onto the target's.

    Each axis has a sign ambiguity; keeping det = +1 leaves four candidates, which ICP then
    tells apart.
    """
    candidates: list[Array] = []
    ps = np.asarray(source.points)
    pt = np.asarray(target.points)
    ms, mt = ps.mean(axis=0), pt.mean(axis=0)
    _, Es = np.linalg.eigh(np.cov((ps - ms).T))
    _, Et = np.linalg.eigh(np.cov((pt - mt).T))
    for sx in (1.0, -1.0):
        for sy in (1.0, -1.0):
            flips = np.diag([sx, sy, 1.0])
            R = Et @ flips @ Es.T
            if np.linalg.det(R) < 0:
                R = Et @ np.diag([sx, sy, -1.0]) @ Es.T
            candidates.append(make_transform(R, mt - R @ ms))
    return candidates


def _fpfh_ransac(source: Any, target: Any, voxel: float, seed: int) -> Array:
    import open3d as o3d

    reg = o3d.pipelines.registration
    feats = []
    for cloud in (source, target):
        _ensure_normals(cloud, 2.0 * voxel)
        feats.append(
            reg.compute_fpfh_feature(  # type: ignore[call-arg]  # 'indices' is optional
                cloud, o3d.geometry.KDTreeSearchParamHybrid(radius=5.0 * voxel, max_nn=100)
            )
        )
    o3d.utility.random.seed(seed)
    distance = 1.5 * voxel
    result = reg.registration_ransac_based_on_feature_matching(
        source,
        target,
        feats[0],
        feats[1],
        True,
        distance,
        reg.TransformationEstimationPointToPoint(False),
        3,
        [
            reg.CorrespondenceCheckerBasedOnEdgeLength(0.9),
            reg.CorrespondenceCheckerBasedOnDistance(distance),
        ],
        reg.RANSACConvergenceCriteria(100000, 0.999),
    )
    return np.asarray(result.transformation, dtype=np.float64).copy()


def _better(a: Registration, b: Registration, tol: float = 1e-6) -> bool:
    """Higher fitness wins; equal fitness (within ``tol``) goes to the lower inlier RMSE."""
    if a.fitness > b.fitness + tol:
        return True
    return abs(a.fitness - b.fitness) <= tol and a.inlier_rmse < b.inlier_rmse


def register_clouds(
    source: Any,
    target: Any,
    init: ArrayLike | None = None,
    voxel: float | None = None,
    seed: int = 0,
) -> Registration:
    """Align ``source`` onto ``target``: global initialisation (when ``init`` is None), then ICP.

    Global candidates are FPFH features matched by RANSAC (Open3D) and the four
    principal-axes alignments; each is refined by point-to-plane ICP on the downsampled
    clouds and then on the full ones, and the one with the highest fitness (ties: lowest
    inlier RMSE) wins. Parts with symmetric shapes can fit equally well in more than one
    pose; a touched-point estimate passed as ``init`` removes that ambiguity.
    """
    if len(source.points) < 3 or len(target.points) < 3:
        raise InputError("point clouds: expected at least 3 points in each cloud")
    spacing = max(_spacing(source), _spacing(target))
    if voxel is None:
        voxel = 2.0 * spacing if spacing > 0 else 1e-3
    src_down = source.voxel_down_sample(voxel)
    tgt_down = target.voxel_down_sample(voxel)
    _ensure_normals(tgt_down, 2.5 * voxel)
    _ensure_normals(target, 2.5 * voxel)

    candidates: list[tuple[str, Array]]
    if init is not None:
        candidates = [("init", np.asarray(init, dtype=np.float64).reshape(4, 4))]
    else:
        candidates = [("fpfh_ransac", _fpfh_ransac(src_down, tgt_down, voxel, seed))]
        candidates += [
            (f"principal_axes_{i}", T)
            for i, T in enumerate(_principal_axes_candidates(source, target))
        ]

    best: Registration | None = None
    for method, T0 in candidates:
        coarse = icp(src_down, tgt_down, T0, max_distance=4.0 * voxel)
        fine = icp(source, target, coarse.target_from_source, max_distance=1.5 * voxel)
        scored = Registration(fine.target_from_source, fine.fitness, fine.inlier_rmse, method)
        if best is None or _better(scored, best):
            best = scored
    assert best is not None
    return best


def transform_error(estimate: ArrayLike, truth: ArrayLike) -> tuple[float, float]:
    """(rotation error in degrees, translation error in the transforms' units)."""
    E = np.asarray(estimate, dtype=np.float64)
    T = np.asarray(truth, dtype=np.float64)
    angle = np.degrees(rotation_angle_between(E[:3, :3], T[:3, :3]))
    return float(angle), float(np.linalg.norm(E[:3, 3] - T[:3, 3]))


def base_from_camera_by_points(
    base_points: ArrayLike,
    camera_points: ArrayLike,
    camera_cloud: Any | None = None,
    base_cloud: Any | None = None,
    name: str = "points",
) -> tuple[Array, dict[str, float]]:
    """The bead workflow's depth-camera calibration: SVD fit of touched pairs, then ICP.

    ``base_points`` (N, 3) were touched with the calibrated TCP; ``camera_points`` (N, 3) are
    the same features in the camera's frame. With both clouds given (the part as the camera
    sees it, and a model of the part in the base frame) the SVD estimate initialises ICP.
    """
    T, rms = rigid_fit(camera_points, base_points, name=name)
    report: dict[str, float] = {"pairs_rms_m": rms, "pairs": float(len(np.asarray(base_points)))}
    if camera_cloud is not None and base_cloud is not None:
        reg = register_clouds(camera_cloud, base_cloud, init=T)
        moved = transform_error(reg.target_from_source, T)
        report.update(
            {
                "icp_fitness": reg.fitness,
                "icp_inlier_rmse_m": reg.inlier_rmse,
                "icp_change_deg": moved[0],
                "icp_change_m": moved[1],
            }
        )
        T = reg.target_from_source
    return T, report


# --- the pointset input file -------------------------------------------------------------------


@dataclass(frozen=True)
class PointSetInput:
    base_points: Array | None  # (N, 3)
    camera_points: Array | None  # (N, 3)
    camera_cloud: Any | None
    base_cloud: Any | None
    base_from_flange: Array | None


def load_pointset_file(path: str) -> PointSetInput:
    """Parse a pointset file; InputError names the file and field.

    YAML or JSON; paths relative to the file; metres and radians::

        point_pairs:                 # features touched with the TCP and found in the camera
          - {base: [x, y, z], camera: [x, y, z]}
        camera_cloud: scan.pcd       # optional: the part as the camera sees it (camera frame)
        base_cloud: part_base.pcd    # optional: the same part in the base frame (model or scan)
        base_from_flange: [x, y, z, rx, ry, rz]   # wrist camera only: flange pose at capture

    At least 3 non-collinear pairs, or both clouds (a global registration then finds the start).
    """
    from pathlib import Path

    import yaml

    from calibration.extrinsics import parse_vector
    from calibration.handeye import parse_pose

    p = Path(path)
    if not p.is_file():
        raise InputError(f"{p}: pointset file not found")
    try:
        data = yaml.safe_load(p.read_text())
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        first = str(exc).splitlines()[0]
        raise InputError(f"{p}: expected YAML or JSON, could not parse it ({first})") from None
    if not isinstance(data, dict):
        raise InputError(f"{p}: expected a mapping with point_pairs and/or camera_cloud/base_cloud")
    base: Array | None = None
    cam: Array | None = None
    if "point_pairs" in data:
        pairs = data["point_pairs"]
        if not isinstance(pairs, list):
            raise InputError(f"{p}: point_pairs: expected a list, got {type(pairs).__name__}")
        b, c = [], []
        for i, pair in enumerate(pairs):
            w = f"{p}: point_pairs[{i}]"
            if not isinstance(pair, dict) or "base" not in pair or "camera" not in pair:
                raise InputError(f"{w}: expected {{base, camera}}, got {pair!r:.60}")
            b.append(parse_vector(pair["base"], 3, f"{w}.base"))
            c.append(parse_vector(pair["camera"], 3, f"{w}.camera"))
        base, cam = np.array(b), np.array(c)
    if ("camera_cloud" in data) != ("base_cloud" in data):
        raise InputError(f"{p}: expected both camera_cloud and base_cloud, or neither")
    clouds: list[Any] = []
    for key in ("camera_cloud", "base_cloud"):
        if key not in data:
            clouds.append(None)
            continue
        cloud_path = p.parent / str(data[key])
        if not cloud_path.is_file():
            raise InputError(f"{p}: {key}: point cloud file {cloud_path} not found")
        clouds.append(load_cloud(str(cloud_path)))
    if base is None and clouds[0] is None:
        raise InputError(f"{p}: expected point_pairs or both camera_cloud and base_cloud")
    flange = (
        parse_pose(data["base_from_flange"], f"{p}: base_from_flange")
        if "base_from_flange" in data
        else None
    )
    return PointSetInput(base, cam, clouds[0], clouds[1], flange)


def calibrate_point_set(
    data: PointSetInput, where: str = "pointset"
) -> tuple[Array, dict[str, Any]]:
    """``base_from_camera`` from pairs (SVD) refined by ICP, or from the clouds alone (global
    registration then ICP). The report says which and how well each step fitted."""
    if data.base_points is not None and data.camera_points is not None:
        T, report = base_from_camera_by_points(
            data.base_points, data.camera_points, data.camera_cloud, data.base_cloud, name=where
        )
        out: dict[str, Any] = dict(report)
        out["initialisation"] = "point_pairs"
        return T, out
    reg = register_clouds(data.camera_cloud, data.base_cloud)
    return reg.target_from_source, {
        "initialisation": reg.method,
        "icp_fitness": reg.fitness,
        "icp_inlier_rmse_m": reg.inlier_rmse,
    }
