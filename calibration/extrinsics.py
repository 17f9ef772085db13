"""Where the fixed camera sits: ``base_from_camera``.

Two ways, both from a camera whose intrinsics are already calibrated:

(a) **Board views at known base poses.** The board is put where the robot knows it (clamped in
    a fixture measured with the TCP, or held by the robot): each view gives ``base_from_board``
    (known) and ``camera_from_board`` (``solvePnP``), so ``base_from_camera = base_from_board @
    inv(camera_from_board)``. The per-view estimates are averaged, then refined jointly: every
    corner of every view, expressed in the base frame, is one 3D–2D correspondence of a single
    ``solvePnP`` (Levenberg–Marquardt from the average). The per-view spread is reported.

(b) **Touched points.** Features touched with the calibrated TCP give base-frame points; the
    same features in the camera give either camera-frame points (a depth camera: least-squares
    rigid fit, Arun/Umeyama, :func:`calibration.point_set.rigid_fit`) or pixels (a 2D camera:
    ``solvePnP`` with SQPnP then Levenberg–Marquardt, at least 4 points).

Input file (YAML or JSON; paths relative to the file; metres and radians)::

    board_views:                      # way (a)
      - image: fixed_000.png
        base_from_board: [x, y, z, rx, ry, rz]     # or a 4x4 row-major matrix
    point_pairs:                      # way (b); each pair has 'camera' (3D) or 'pixel' (2D)
      - base: [x, y, z]
        camera: [x, y, z]
      - base: [x, y, z]
        pixel: [u, v]

A file holds ``board_views`` or ``point_pairs``. Board views need ``--board`` and ``--square``.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import yaml
from numpy.typing import NDArray

from app.errors import InputError
from calibration.boards import Chessboard, solve_board_pose
from calibration.camera import CameraModel
from calibration.handeye import mean_transform, parse_pose
from calibration.point_set import rigid_fit
from calibration.se3 import invert, make_transform, rotation_angle_between, transform_points

Array = NDArray[np.float64]


@dataclass(frozen=True)
class FixedResult:
    base_from_camera: Array
    method: str  # "board_views", "point_pairs_3d" or "point_pairs_pixels"
    rms: float  # px for board views and pixel pairs, m for 3D pairs
    per_view: dict[str, dict[str, float]]  # view name -> deviation of its own estimate

    def summary(self) -> dict[str, Any]:
        unit = "m" if self.method == "point_pairs_3d" else "px"
        return {
            "method": self.method,
            "base_from_camera": self.base_from_camera.tolist(),
            "camera_position_base_m": self.base_from_camera[:3, 3].tolist(),
            f"rms_{unit}": self.rms,
            "per_view": self.per_view,
        }


def _deviation(a: Array, b: Array) -> dict[str, float]:
    return {
        "rotation_deg": float(np.degrees(rotation_angle_between(a[:3, :3], b[:3, :3]))),
        "translation_mm": float(1000.0 * np.linalg.norm(a[:3, 3] - b[:3, 3])),
    }


def _pnp_refine(
    camera: CameraModel, obj: Array, img: Array, camera_from_base0: Array
) -> tuple[Array, float]:
    rvec0, _ = cv2.Rodrigues(camera_from_base0[:3, :3])
    tvec0 = camera_from_base0[:3, 3].reshape(3, 1).copy()
    K, dist = camera.camera_matrix, camera.distortion
    obj_c = obj.reshape(-1, 1, 3)
    img_c = img.reshape(-1, 1, 2)
    rvec, tvec = cv2.solvePnPRefineLM(obj_c, img_c, K, dist, rvec0, tvec0)
    projected, _ = cv2.projectPoints(obj_c, rvec, tvec, K, dist)
    err = projected.reshape(-1, 2) - img
    R, _ = cv2.Rodrigues(rvec)
    return make_transform(R, np.asarray(tvec).ravel()), float(
        np.sqrt(np.mean(np.sum(err**2, axis=1)))
    )


def fixed_from_board_views(
    camera: CameraModel,
    board: Chessboard,
    views: Sequence[tuple[str, Array, Array]],
) -> FixedResult:
    """``views``: (name, detected corners (N, 2), base_from_board 4x4) per view."""
    if not views:
        raise InputError("board_views: expected at least one view with the board found, got none")
    estimates = []
    for _name, corners, base_from_board in views:
        camera_from_board, _ = solve_board_pose(camera, corners, board)
        estimates.append(base_from_board @ invert(camera_from_board))
    mean = mean_transform(estimates)
    obj = np.concatenate([transform_points(T, board.object_points()) for _, _, T in views])
    img = np.concatenate([c for _, c, _ in views])
    camera_from_base, rms = _pnp_refine(camera, obj, img, invert(mean))
    base_from_camera = invert(camera_from_base)
    per_view = {
        name: _deviation(E, base_from_camera)
        for (name, _, _), E in zip(views, estimates, strict=True)
    }
    return FixedResult(base_from_camera, "board_views", rms, per_view)


def fixed_from_points(
    base_points: Array, camera_points: Array, where: str = "point_pairs"
) -> FixedResult:
    """Depth camera: rigid fit of camera-frame points onto the touched base-frame points."""
    T, rms = rigid_fit(camera_points, base_points, name=where)
    return FixedResult(T, "point_pairs_3d", rms, {})


def fixed_from_pixels(
    camera: CameraModel, base_points: Array, pixels: Array, where: str = "point_pairs"
) -> FixedResult:
    """2D camera: PnP of touched base-frame points and where they appear in the image."""
    obj = np.asarray(base_points, dtype=np.float64).reshape(-1, 3)
    img = np.asarray(pixels, dtype=np.float64).reshape(-1, 2)
    if len(obj) < 4:
        raise InputError(f"{where}: expected at least 4 base/pixel pairs, got {len(obj)}")
    centred = obj - obj.mean(axis=0)
    s = np.linalg.svd(centred, compute_uv=False)
    if s[1] < 1e-6 * max(s[0], 1e-12):
        raise InputError(
            f"{where}: the touched points are collinear; expected points spread over a plane"
        )
    ok, rvec, tvec = cv2.solvePnP(
        obj.reshape(-1, 1, 3),
        img.reshape(-1, 1, 2),
        camera.camera_matrix,
        camera.distortion,
        flags=cv2.SOLVEPNP_SQPNP,
    )
    if not ok:
        raise InputError(f"{where}: solvePnP found no camera pose for these pairs")
    R, _ = cv2.Rodrigues(rvec)
    camera_from_base, rms = _pnp_refine(
        camera, obj, img, make_transform(R, np.asarray(tvec).ravel())
    )
    return FixedResult(invert(camera_from_base), "point_pairs_pixels", rms, {})


# --- the input file ---------------------------------------------------------------------------


def parse_vector(value: Any, n: int, where: str) -> Array:
    try:
        a = np.asarray(value, dtype=np.float64).ravel()
    except (TypeError, ValueError):
        raise InputError(f"{where}: expected {n} numbers, got {value!r:.60}") from None
    if a.size != n or not np.all(np.isfinite(a)):
        raise InputError(f"{where}: expected {n} finite numbers, got {value!r:.60}")
    return a


def load_fixed_file(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Parse the input file. Returns ``{"board_views": [(image_path, base_from_board)]}`` or
    ``{"point_pairs": (base (N,3), camera (N,3) | None, pixel (N,2) | None)}``."""
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{p}: input file not found")
    try:
        data = yaml.safe_load(p.read_text())
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        raise InputError(
            f"{p}: expected YAML or JSON, could not parse it ({str(exc).splitlines()[0]})"
        ) from None
    if not isinstance(data, dict) or not ({"board_views", "point_pairs"} & set(data)):
        raise InputError(f"{p}: expected a mapping with 'board_views' or 'point_pairs'")
    if "board_views" in data and "point_pairs" in data:
        raise InputError(f"{p}: expected either 'board_views' or 'point_pairs', got both")
    if "board_views" in data:
        views = data["board_views"]
        if not isinstance(views, list) or not views:
            raise InputError(f"{p}: board_views: expected a non-empty list")
        out = []
        for i, v in enumerate(views):
            if not isinstance(v, dict) or "image" not in v or "base_from_board" not in v:
                raise InputError(
                    f"{p}: board_views[{i}]: expected {{image, base_from_board}}, got {v!r:.60}"
                )
            out.append(
                (
                    p.parent / str(v["image"]),
                    parse_pose(v["base_from_board"], f"{p}: board_views[{i}].base_from_board"),
                )
            )
        return {"board_views": out}
    pairs = data["point_pairs"]
    if not isinstance(pairs, list) or not pairs:
        raise InputError(f"{p}: point_pairs: expected a non-empty list")
    base, cam, pix = [], [], []
    for i, pair in enumerate(pairs):
        w = f"{p}: point_pairs[{i}]"
        if (
            not isinstance(pair, dict)
            or "base" not in pair
            or not ({"camera", "pixel"} & set(pair))
        ):
            raise InputError(f"{w}: expected {{base, camera}} or {{base, pixel}}, got {pair!r:.60}")
        base.append(parse_vector(pair["base"], 3, f"{w}.base"))
        if "camera" in pair:
            cam.append(parse_vector(pair["camera"], 3, f"{w}.camera"))
        if "pixel" in pair:
            pix.append(parse_vector(pair["pixel"], 2, f"{w}.pixel"))
    if cam and len(cam) != len(base):
        raise InputError(
            f"{p}: point_pairs: expected 'camera' in every pair, got {len(cam)} of {len(base)}"
        )
    if pix and len(pix) != len(base):
        raise InputError(
            f"{p}: point_pairs: expected 'pixel' in every pair, got it in {len(pix)} of {len(base)}"
        )
    return {
        "point_pairs": (
            np.array(base),
            np.array(cam) if cam else None,
            np.array(pix) if pix else None,
        )
    }
