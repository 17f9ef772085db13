"""Eye-in-hand calibration: ``flange_from_camera`` from robot flange poses and board views.

Each station i gives ``base_from_flange[i]`` (the robot's reported flange pose) and
``camera_from_target[i]`` (the board pose seen by the wrist camera, from ``solvePnP``). The board
does not move, so ``base_from_flange[i] @ X @ camera_from_target[i]`` is the same
``base_from_target`` for every i; ``X = flange_from_camera`` is solved by OpenCV's
``calibrateHandEye`` with each of its five methods (Tsai–Lenz, Park–Martin, Horaud–Dornaika,
Andreff, Daniilidis). Their spread is reported: methods that disagree by more than the noise
say the data are poor (too little rotation, a wrong pose convention, mismatched order).

The result chosen is the method whose X makes the board's base-frame position most consistent
across stations (the smallest scatter of the board's corners in the base frame). With pixel
corners and intrinsics available, :func:`refine_hand_eye` then jointly refines X and
``base_from_target`` by minimising the reprojection error of every corner in every view — the
quantity the image noise actually perturbs — starting from that choice.

Pose file (``poses.json``, written by :mod:`calibration.capture`, read by
:func:`load_pose_file`), units metres and radians::

    {"frame": "base_from_flange",
     "views": [{"image": "view_000.png", "base_from_flange": [x, y, z, rx, ry, rz]}, ...]}

``base_from_flange`` may also be a 4x4 row-major matrix. The parallel form
``{"images": [...], "base_from_flange": [...]}`` is accepted too; both lists must have the same
length. Image paths are relative to the pose file.
"""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from app.errors import InputError
from calibration.boards import Chessboard
from calibration.camera import CameraModel
from calibration.se3 import (
    invert,
    is_rotation,
    make_transform,
    matrix_to_rotvec,
    pose_to_matrix,
    rotation_angle_between,
    rotvec_to_matrix,
    transform_points,
)

Array = NDArray[np.float64]

METHODS: dict[str, int] = {
    "tsai": cv2.CALIB_HAND_EYE_TSAI,
    "park": cv2.CALIB_HAND_EYE_PARK,
    "horaud": cv2.CALIB_HAND_EYE_HORAUD,
    "andreff": cv2.CALIB_HAND_EYE_ANDREFF,
    "daniilidis": cv2.CALIB_HAND_EYE_DANIILIDIS,
}

MIN_STATIONS = 3
# Below this much relative rotation a motion carries no rotation information (deg).
MIN_MOTION_DEG = 2.0
# The motions' rotation axes must span more than one direction: the second singular value of
# the stacked unit axes (relative to the first) must exceed sin of this angle.
MIN_AXIS_SPREAD_DEG = 5.0
# Rotation angles of the same motion seen by the robot and by the camera must agree: more than
# this and the poses do not belong to the images (order, convention, units).
MAX_ANGLE_MISMATCH_DEG = 3.0


def parse_pose(value: Any, where: str) -> Array:
    """A UR pose ``[x, y, z, rx, ry, rz]`` or a 4x4 (nested or flat 16) to a rigid 4x4."""
    try:
        a = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(
            f"{where}: expected [x, y, z, rx, ry, rz] or a 4x4 matrix, got {value!r:.60}"
        ) from None
    if a.size == 6 and a.ndim == 1:
        T = pose_to_matrix(a) if np.all(np.isfinite(a)) else np.full((4, 4), np.nan)
    elif a.size == 16:
        T = a.reshape(4, 4)
    else:
        raise InputError(
            f"{where}: expected [x, y, z, rx, ry, rz] or a 4x4 matrix, got shape {a.shape}"
        )
    if not np.all(np.isfinite(T)):
        raise InputError(f"{where}: expected finite numbers, got {value!r:.60}")
    if not is_rotation(T[:3, :3], tol=1e-5) or not np.allclose(T[3], [0, 0, 0, 1]):
        raise InputError(
            f"{where}: expected a rigid transform (orthonormal rotation, last row 0 0 0 1)"
        )
    return T


@dataclass(frozen=True)
class PoseFileEntry:
    image: Path
    base_from_flange: Array


def load_pose_file(path: str | os.PathLike[str]) -> list[PoseFileEntry]:
    """Read ``poses.json`` (see the module docstring); InputError names the file and field."""
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{p}: pose file not found")
    try:
        data = json.loads(p.read_text())
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError(f"{p}: expected JSON, could not parse it ({exc})") from None
    if not isinstance(data, dict):
        raise InputError(f"{p}: expected a JSON object with 'views', got {type(data).__name__}")
    frame = data.get("frame", "base_from_flange")
    if frame != "base_from_flange":
        raise InputError(f"{p}: frame: expected 'base_from_flange', got {frame!r}")
    entries: list[PoseFileEntry] = []
    if "views" in data:
        views = data["views"]
        if not isinstance(views, list):
            raise InputError(f"{p}: views: expected a list, got {type(views).__name__}")
        for i, view in enumerate(views):
            if not isinstance(view, dict) or "image" not in view or "base_from_flange" not in view:
                raise InputError(
                    f"{p}: views[{i}]: expected {{image, base_from_flange}}, got {view!r:.60}"
                )
            T = parse_pose(view["base_from_flange"], f"{p}: views[{i}].base_from_flange")
            entries.append(PoseFileEntry(p.parent / str(view["image"]), T))
    elif "images" in data and "base_from_flange" in data:
        images, poses = data["images"], data["base_from_flange"]
        if not isinstance(images, list) or not isinstance(poses, list):
            raise InputError(f"{p}: images/base_from_flange: expected two lists")
        if len(images) != len(poses):
            raise InputError(
                f"{p}: expected as many base_from_flange poses as images, got {len(poses)} poses "
                f"for {len(images)} images"
            )
        for i, (image, pose) in enumerate(zip(images, poses, strict=True)):
            T = parse_pose(pose, f"{p}: base_from_flange[{i}]")
            entries.append(PoseFileEntry(p.parent / str(image), T))
    else:
        raise InputError(f"{p}: expected key 'views' (or 'images' with 'base_from_flange')")
    if not entries:
        raise InputError(f"{p}: views: expected at least {MIN_STATIONS} stations, got none")
    return entries


# --- checks ---------------------------------------------------------------------------------


def check_motions(
    base_from_flange: Sequence[Array],
    camera_from_target: Sequence[Array] | None = None,
    where: str = "poses",
) -> dict[str, float]:
    """Refuse data from which X cannot be found, before any solver runs.

    Degenerate: fewer than 3 stations; pure translation (no relative rotation); all rotations
    about one axis (the translation along that axis is then unobservable). With camera poses
    given, also refuse robot and camera motions whose rotation angles disagree.
    """
    n = len(base_from_flange)
    if camera_from_target is not None and len(camera_from_target) != n:
        raise InputError(
            f"{where}: expected as many board views as robot poses, got {len(camera_from_target)} "
            f"views for {n} poses"
        )
    if n < MIN_STATIONS:
        raise InputError(f"{where}: expected at least {MIN_STATIONS} stations, got {n}")
    rotvecs = []
    mismatch = 0.0
    for i in range(n):
        for j in range(i + 1, n):
            A = invert(base_from_flange[i]) @ base_from_flange[j]
            rv = matrix_to_rotvec(A[:3, :3])
            rotvecs.append(rv)
            if camera_from_target is not None:
                B = camera_from_target[i] @ invert(camera_from_target[j])
                angle_b = float(np.linalg.norm(matrix_to_rotvec(B[:3, :3])))
                mismatch = max(mismatch, abs(float(np.linalg.norm(rv)) - angle_b))
    angles = np.degrees(np.linalg.norm(np.array(rotvecs), axis=1))
    if angles.max() < MIN_MOTION_DEG:
        raise InputError(
            f"{where}: degenerate motion: the flange rotations differ by at most "
            f"{angles.max():.2f} deg (pure translation); expected rotations of tens of degrees "
            f"about at least two axes"
        )
    axes = np.array(
        [
            rv / np.linalg.norm(rv)
            for rv, a in zip(rotvecs, angles, strict=True)
            if a >= MIN_MOTION_DEG
        ]
    )
    s = np.linalg.svd(axes, compute_uv=False) if len(axes) >= 2 else np.array([1.0, 0.0])
    spread = float(s[1] / s[0]) if s.size > 1 else 0.0
    if spread < np.sin(np.radians(MIN_AXIS_SPREAD_DEG)):
        raise InputError(
            f"{where}: degenerate motion: every flange rotation is about one axis; expected "
            f"rotations about at least two non-parallel axes"
        )
    if camera_from_target is not None and np.degrees(mismatch) > MAX_ANGLE_MISMATCH_DEG:
        raise InputError(
            f"{where}: the robot and camera motions disagree by up to {np.degrees(mismatch):.1f} "
            f"deg of rotation; expected base_from_flange poses in the same order as the images "
            f"(flange, not TCP; metres and radians)"
        )
    return {
        "stations": float(n),
        "max_motion_deg": float(angles.max()),
        "axis_spread": spread,
        "angle_mismatch_deg": float(np.degrees(mismatch)),
    }


# --- solving --------------------------------------------------------------------------------


@dataclass(frozen=True)
class MethodResult:
    method: str
    flange_from_camera: Array
    scatter_m: float  # RMS scatter of the board's points in the base frame across stations
    base_from_target: Array  # the mean board pose implied by this X


@dataclass(frozen=True)
class HandEyeResult:
    flange_from_camera: Array
    chosen: str
    methods: dict[str, MethodResult]
    spread_deg: float  # largest rotation difference between any method and the chosen one
    spread_m: float  # largest translation difference between any method and the chosen one
    checks: dict[str, float]
    base_from_target: Array
    reprojection_rms_px: float | None = None

    def summary(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "chosen": self.chosen,
            "flange_from_camera": self.flange_from_camera.tolist(),
            "flange_from_camera_pose": pose_list(self.flange_from_camera),
            "spread_between_methods": {
                "rotation_deg": self.spread_deg,
                "translation_mm": self.spread_m * 1000.0,
                "median_rotation_deg": self.checks.get("spread_median_deg"),
                "median_translation_mm": self.checks.get("spread_median_mm"),
            },
            "methods": {
                name: {
                    "flange_from_camera_pose": pose_list(r.flange_from_camera),
                    "board_scatter_mm": r.scatter_m * 1000.0,
                    "vs_chosen_deg": float(
                        np.degrees(
                            rotation_angle_between(
                                r.flange_from_camera[:3, :3], self.flange_from_camera[:3, :3]
                            )
                        )
                    ),
                    "vs_chosen_mm": float(
                        1000.0
                        * np.linalg.norm(
                            r.flange_from_camera[:3, 3] - self.flange_from_camera[:3, 3]
                        )
                    ),
                }
                for name, r in self.methods.items()
            },
            "checks": self.checks,
            "base_from_target": self.base_from_target.tolist(),
        }
        if self.reprojection_rms_px is not None:
            out["reprojection_rms_px"] = self.reprojection_rms_px
        return out


def pose_list(T: Array) -> list[float]:
    return [float(x) for x in np.concatenate([T[:3, 3], matrix_to_rotvec(T[:3, :3])])]


def mean_transform(transforms: Sequence[Array]) -> Array:
    rot = Rotation.from_matrix(np.array([T[:3, :3] for T in transforms])).mean()
    t = np.mean([T[:3, 3] for T in transforms], axis=0)
    return make_transform(rot.as_matrix(), t)


def target_scatter(
    base_from_flange: Sequence[Array],
    camera_from_target: Sequence[Array],
    flange_from_camera: Array,
    target_points: Array,
) -> tuple[float, Array]:
    """RMS scatter (m) of the target points in the base frame over stations, and their mean pose."""
    chains = [
        B @ flange_from_camera @ C
        for B, C in zip(base_from_flange, camera_from_target, strict=True)
    ]
    pts = np.array([transform_points(T, target_points) for T in chains])  # (n, m, 3)
    scatter = float(np.sqrt(np.mean(np.sum((pts - pts.mean(axis=0)) ** 2, axis=-1))))
    return scatter, mean_transform(chains)


def solve_hand_eye(
    base_from_flange: Sequence[ArrayLike],
    camera_from_target: Sequence[ArrayLike],
    methods: Sequence[str] = tuple(METHODS),
    target_points: ArrayLike | None = None,
    where: str = "poses",
    check: bool = True,
) -> HandEyeResult:
    """``flange_from_camera`` by each OpenCV method; the most self-consistent one is chosen.

    ``target_points`` (m, 3) in the target frame measure consistency (the board's corners);
    by default the corners of a 0.2 m cube about the target origin.
    """
    B = [np.asarray(T, dtype=np.float64).reshape(4, 4) for T in base_from_flange]
    C = [np.asarray(T, dtype=np.float64).reshape(4, 4) for T in camera_from_target]
    checks = check_motions(B, C, where) if check else {}
    unknown = [m for m in methods if m not in METHODS]
    if unknown or not methods:
        raise InputError(
            f"--method: expected some of {', '.join(METHODS)}, got {', '.join(unknown) or 'none'}"
        )
    pts = (
        np.asarray(target_points, dtype=np.float64).reshape(-1, 3)
        if target_points is not None
        else 0.1
        * np.array(
            [[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=np.float64
        )
    )
    R_g2b = [T[:3, :3] for T in B]
    t_g2b = [T[:3, 3].reshape(3, 1) for T in B]
    R_t2c = [T[:3, :3] for T in C]
    t_t2c = [T[:3, 3].reshape(3, 1) for T in C]
    results: dict[str, MethodResult] = {}
    for name in methods:
        R, t = cv2.calibrateHandEye(R_g2b, t_g2b, R_t2c, t_t2c, method=METHODS[name])
        X = make_transform(np.asarray(R, dtype=np.float64), np.asarray(t, dtype=np.float64).ravel())
        if not (np.all(np.isfinite(X)) and is_rotation(X[:3, :3], tol=1e-6)):
            continue  # a method that fails on these data is left out, the others still count
        scatter, mean_target = target_scatter(B, C, X, pts)
        results[name] = MethodResult(name, X, scatter, mean_target)
    if not results:
        raise InputError(f"{where}: no hand-eye method found a solution; check the poses and views")
    chosen = min(results.values(), key=lambda r: r.scatter_m)
    return _with_spread(
        results, chosen.method, chosen.flange_from_camera, chosen.base_from_target, checks
    )


def _with_spread(
    results: dict[str, MethodResult],
    chosen: str,
    X: Array,
    base_from_target: Array,
    checks: dict[str, float],
    rms_px: float | None = None,
) -> HandEyeResult:
    deg = {
        name: float(np.degrees(rotation_angle_between(r.flange_from_camera[:3, :3], X[:3, :3])))
        for name, r in results.items()
    }
    metres = {
        name: float(np.linalg.norm(r.flange_from_camera[:3, 3] - X[:3, 3]))
        for name, r in results.items()
    }
    spread_deg, spread_m = max(deg.values()), max(metres.values())
    checks = dict(checks)
    # The median says whether the methods agree as a whole; the largest names one outlier
    # (Andreff's linear translation is typically it under noise).
    checks["spread_median_deg"] = float(np.median(list(deg.values())))
    checks["spread_median_mm"] = 1000.0 * float(np.median(list(metres.values())))
    return HandEyeResult(
        flange_from_camera=X,
        chosen=chosen,
        methods=results,
        spread_deg=spread_deg,
        spread_m=spread_m,
        checks=checks,
        base_from_target=base_from_target,
        reprojection_rms_px=rms_px,
    )


def _pack(T: Array) -> Array:
    return np.concatenate([matrix_to_rotvec(T[:3, :3]), T[:3, 3]])


def _unpack(x: Array) -> Array:
    return make_transform(rotvec_to_matrix(x[:3]), x[3:6])


def reprojection_residuals(
    camera: CameraModel,
    board: Chessboard,
    corners: Sequence[Array],
    base_from_flange: Sequence[Array],
    flange_from_camera: Array,
    base_from_target: Array,
) -> Array:
    """Pixel residuals (views*corners*2,) of the board seen through the hand-eye chain."""
    obj = board.object_points()
    out = []
    for uv, Bf in zip(corners, base_from_flange, strict=True):
        camera_from_target = invert(Bf @ flange_from_camera) @ base_from_target
        projected = camera.project(transform_points(camera_from_target, obj))
        out.append((projected - uv).ravel())
    return np.concatenate(out)


def _correct(B: Array, delta: Array) -> Array:
    """A reported flange pose with a correction: rotation (base axes, about the flange origin)
    and translation — the same model as the controller's reporting error."""
    return make_transform(rotvec_to_matrix(delta[:3]) @ B[:3, :3], B[:3, 3] + delta[3:6])


def refine_hand_eye(
    result: HandEyeResult,
    camera: CameraModel,
    board: Chessboard,
    corners: Sequence[Array],
    base_from_flange: Sequence[Array],
    camera_from_target: Sequence[Array],
    pose_sigma_m: float = 1e-4,
    pose_sigma_deg: float = 0.05,
    pixel_sigma_px: float | None = None,
) -> HandEyeResult:
    """Maximum-likelihood refinement: X, ``base_from_target`` and a small correction of every
    reported flange pose, minimising corner reprojection errors (weighted by the pixel noise)
    plus the pose corrections (weighted by the robot's pose noise).

    Why the pose corrections: a flange pose error shifts a whole view coherently, which 54
    corners do not average away; treating the robot poses as exact lets that error leak into
    X (measured: 0.36 deg with 0.05 deg pose noise, against 0.06 deg for Tsai). Modelling it
    gives the estimator both noise sources at their true weight. ``pixel_sigma_px`` defaults
    to the median per-view PnP residual, i.e. the corner noise these images actually have.
    """
    B = [np.asarray(T, dtype=np.float64) for T in base_from_flange]
    n = len(B)
    obj = board.object_points()
    m = len(obj)
    if pixel_sigma_px is None:
        rms = []
        for uv, C in zip(corners, camera_from_target, strict=True):
            projected = camera.project(transform_points(C, obj))
            rms.append(float(np.sqrt(np.mean(np.sum((projected - uv) ** 2, axis=1)))))
        # PnP absorbs 6 of the 2m degrees of freedom; undo that bias, floor at 0.05 px.
        pixel_sigma_px = max(0.05, float(np.median(rms)) * np.sqrt(2 * m / (2 * m - 6)))
    sig_r = max(np.radians(pose_sigma_deg), 1e-9)
    sig_t = max(pose_sigma_m, 1e-9)

    def fun(x: Array) -> Array:
        X, Z = _unpack(x[:6]), _unpack(x[6:12])
        deltas = x[12:].reshape(n, 6)
        flanges = [_correct(Bi, d) for Bi, d in zip(B, deltas, strict=True)]
        pix = reprojection_residuals(camera, board, corners, flanges, X, Z) / pixel_sigma_px
        prior = np.concatenate([deltas[:, :3] / sig_r, deltas[:, 3:] / sig_t], axis=1).ravel()
        return np.concatenate([pix, prior])

    # Sparsity: view i's pixels depend on X, Z and its own correction only.
    sparsity = np.zeros((n * m * 2 + n * 6, 12 + 6 * n), dtype=bool)
    for i in range(n):
        rows = slice(i * m * 2, (i + 1) * m * 2)
        sparsity[rows, :12] = True
        sparsity[rows, 12 + 6 * i : 18 + 6 * i] = True
    sparsity[n * m * 2 :, 12:] = np.eye(6 * n, dtype=bool)

    x0 = np.concatenate(
        [_pack(result.flange_from_camera), _pack(result.base_from_target), np.zeros(6 * n)]
    )
    sol = least_squares(
        fun, x0, method="trf", loss="soft_l1", f_scale=3.0, x_scale="jac", jac_sparsity=sparsity
    )
    X, Z = _unpack(sol.x[:6]), _unpack(sol.x[6:12])
    deltas = sol.x[12:].reshape(n, 6)
    flanges = [_correct(Bi, d) for Bi, d in zip(B, deltas, strict=True)]
    r = reprojection_residuals(camera, board, corners, flanges, X, Z).reshape(-1, 2)
    rms_px = float(np.sqrt(np.mean(np.sum(r**2, axis=1))))
    scatter, _ = target_scatter(B, camera_from_target, X, obj)
    methods = dict(result.methods)
    methods["refined"] = MethodResult("refined", X, scatter, Z)
    checks = dict(result.checks)
    checks["pixel_sigma_px"] = pixel_sigma_px
    checks["max_pose_correction_mm"] = float(1000 * np.abs(deltas[:, 3:]).max())
    checks["max_pose_correction_deg"] = float(
        np.degrees(np.linalg.norm(deltas[:, :3], axis=1).max())
    )
    return _with_spread(methods, "refined", X, Z, checks, rms_px)
