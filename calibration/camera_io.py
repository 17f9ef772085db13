"""Camera files: ROS ``camera_info`` YAML plus the mount transform.

Keys: ``image_width``, ``image_height``, ``camera_name``, ``camera_matrix``,
``distortion_model: plumb_bob``, ``distortion_coefficients`` (each matrix as
``{rows, cols, data}``), and ``base_from_camera`` (fixed camera) or ``flange_from_camera``
(wrist camera) as a 4x4 row-major matrix in metres. ``rectification_matrix`` and
``projection_matrix`` are written for ROS tools and ignored on reading.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from app.errors import InputError
from app.io_utils import write_text
from calibration.camera import CameraModel
from calibration.se3 import is_rotation

REQUIRED_KEYS = (
    "image_width",
    "image_height",
    "camera_matrix",
    "distortion_model",
    "distortion_coefficients",
)


def _matrix(data: dict[str, Any], key: str, path: Path, shape: tuple[int, int]) -> np.ndarray:
    entry = data.get(key)
    if not isinstance(entry, dict) or "data" not in entry:
        raise InputError(f"{path}: {key}: expected {{rows, cols, data}}, got {entry!r:.60}")
    try:
        values = np.asarray(entry["data"], dtype=np.float64).ravel()
    except (TypeError, ValueError):
        raise InputError(
            f"{path}: {key}.data: expected numbers, got {entry['data']!r:.60}"
        ) from None
    rows, cols = entry.get("rows", shape[0]), entry.get("cols", shape[1])
    if values.size != shape[0] * shape[1] or (rows, cols) != shape:
        raise InputError(
            f"{path}: {key}: expected {shape[0]}x{shape[1]} values, got {rows}x{cols} "
            f"with {values.size} values"
        )
    if not np.all(np.isfinite(values)):
        raise InputError(f"{path}: {key}: expected finite values, got {values.tolist()}")
    return values.reshape(shape)


def _transform(data: dict[str, Any], key: str, path: Path) -> np.ndarray | None:
    if key not in data:
        return None
    T = _matrix(data, key, path, (4, 4))
    if not is_rotation(T[:3, :3], tol=1e-5) or not np.allclose(T[3], [0, 0, 0, 1]):
        raise InputError(f"{path}: {key}: expected a rigid 4x4 transform (orthonormal rotation)")
    return T


def camera_from_dict(data: Any, path: str | os.PathLike[str] = "<camera>") -> CameraModel:
    p = Path(path)
    if not isinstance(data, dict):
        raise InputError(
            f"{p}: expected a YAML mapping of camera_info keys, got {type(data).__name__}"
        )
    missing = [k for k in REQUIRED_KEYS if k not in data]
    if missing:
        raise InputError(f"{p}: missing key(s) {', '.join(missing)}")
    try:
        width, height = int(data["image_width"]), int(data["image_height"])
    except (TypeError, ValueError):
        raise InputError(f"{p}: image_width/image_height: expected integers") from None
    if width <= 0 or height <= 0:
        raise InputError(f"{p}: image_width/image_height: expected > 0, got {width}x{height}")
    model = data["distortion_model"]
    if model != "plumb_bob":
        raise InputError(f"{p}: distortion_model: expected 'plumb_bob', got {model!r}")
    K = _matrix(data, "camera_matrix", p, (3, 3))
    if K[0, 0] <= 0 or K[1, 1] <= 0 or not np.allclose(K[2], [0, 0, 1]):
        raise InputError(f"{p}: camera_matrix: expected fx, fy > 0 and last row [0, 0, 1]")
    dist_entry = data["distortion_coefficients"]
    n = int(dist_entry.get("cols", 5)) if isinstance(dist_entry, dict) else 5
    if n not in (4, 5, 8):
        raise InputError(f"{p}: distortion_coefficients: expected 5 values, got {n}")
    dist = _matrix(data, "distortion_coefficients", p, (1, n)).ravel()
    return CameraModel(
        width=width,
        height=height,
        camera_matrix=K,
        distortion=dist[:5],
        name=str(data.get("camera_name", p.stem)),
        base_from_camera=_transform(data, "base_from_camera", p),
        flange_from_camera=_transform(data, "flange_from_camera", p),
    )


def load_camera(path: str | os.PathLike[str]) -> CameraModel:
    """Read and validate a camera file; InputError names the file and key on any problem."""
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{p}: camera file not found")
    try:
        data = yaml.safe_load(p.read_text())
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        raise InputError(f"{p}: expected camera_info YAML, could not parse it ({exc})") from None
    return camera_from_dict(data, p)


def _entry(matrix: np.ndarray) -> dict[str, Any]:
    m = np.atleast_2d(np.asarray(matrix, dtype=np.float64))
    return {"rows": int(m.shape[0]), "cols": int(m.shape[1]), "data": [float(x) for x in m.ravel()]}


def camera_to_dict(camera: CameraModel) -> dict[str, Any]:
    P = np.zeros((3, 4))
    P[:, :3] = camera.camera_matrix
    data: dict[str, Any] = {
        "image_width": camera.width,
        "image_height": camera.height,
        "camera_name": camera.name,
        "camera_matrix": _entry(camera.camera_matrix),
        "distortion_model": "plumb_bob",
        "distortion_coefficients": _entry(camera.distortion.reshape(1, 5)),
        "rectification_matrix": _entry(np.eye(3)),
        "projection_matrix": _entry(P),
    }
    if camera.base_from_camera is not None:
        data["base_from_camera"] = _entry(camera.base_from_camera)
    if camera.flange_from_camera is not None:
        data["flange_from_camera"] = _entry(camera.flange_from_camera)
    return data


def save_camera(path: str | os.PathLike[str], camera: CameraModel) -> Path:
    """Write a camera file atomically."""
    text = yaml.safe_dump(camera_to_dict(camera), sort_keys=False, default_flow_style=None)
    return write_text(path, text)
