"""Rigid transforms (SE(3)) and UR axis-angle poses.

A transform is a 4x4 homogeneous matrix named for what it maps: ``base_from_camera`` takes points
expressed in the camera frame to the base frame, so ``p_base = base_from_camera @ p_camera``.
A UR pose is ``[x, y, z, rx, ry, rz]``: metres and an axis-angle rotation vector in radians.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation

Matrix = NDArray[np.float64]


def make_transform(rotation: ArrayLike, translation: ArrayLike) -> Matrix:
    """Build a 4x4 transform from a 3x3 rotation and a translation (3,)."""
    R = np.asarray(rotation, dtype=np.float64).reshape(3, 3)
    t = np.asarray(translation, dtype=np.float64).reshape(3)
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = t
    return T


def invert(transform: ArrayLike) -> Matrix:
    """Inverse of a rigid transform, using R^T rather than a general matrix inverse."""
    T = np.asarray(transform, dtype=np.float64)
    R = T[:3, :3]
    t = T[:3, 3]
    return make_transform(R.T, -R.T @ t)


def transform_points(transform: ArrayLike, points: ArrayLike) -> Matrix:
    """Apply a transform to points of shape (*, 3); returns the same shape."""
    T = np.asarray(transform, dtype=np.float64)
    p = np.asarray(points, dtype=np.float64)
    if p.shape[-1] != 3:
        raise ValueError(f"points must have shape (*, 3). Got {p.shape}")
    out: Matrix = p @ T[:3, :3].T + T[:3, 3]
    return out


def transform_vectors(transform: ArrayLike, vectors: ArrayLike) -> Matrix:
    """Rotate direction vectors (*, 3) by the transform's rotation (no translation)."""
    T = np.asarray(transform, dtype=np.float64)
    v = np.asarray(vectors, dtype=np.float64)
    out: Matrix = v @ T[:3, :3].T
    return out


def rotvec_to_matrix(rotvec: ArrayLike) -> Matrix:
    """Axis-angle rotation vector (3,) in radians to a 3x3 rotation matrix."""
    out: Matrix = Rotation.from_rotvec(np.asarray(rotvec, dtype=np.float64)).as_matrix()
    return out


def matrix_to_rotvec(rotation: ArrayLike) -> Matrix:
    """3x3 rotation matrix to an axis-angle vector with angle in [0, pi]."""
    out: Matrix = Rotation.from_matrix(np.asarray(rotation, dtype=np.float64)).as_rotvec()
    return out


def pose_to_matrix(pose: ArrayLike) -> Matrix:
    """UR pose ``[x, y, z, rx, ry, rz]`` to a 4x4 transform (base_from_tcp for a TCP pose)."""
    p = np.asarray(pose, dtype=np.float64).reshape(6)
    return make_transform(rotvec_to_matrix(p[3:]), p[:3])


def matrix_to_pose(transform: ArrayLike) -> Matrix:
    """4x4 transform to a UR pose ``[x, y, z, rx, ry, rz]``."""
    T = np.asarray(transform, dtype=np.float64)
    return np.concatenate([T[:3, 3], matrix_to_rotvec(T[:3, :3])])


def rotation_about(axis: ArrayLike, angle: float) -> Matrix:
    """3x3 rotation by ``angle`` radians about ``axis`` (need not be unit)."""
    a = np.asarray(axis, dtype=np.float64)
    n = float(np.linalg.norm(a))
    if n == 0.0:
        raise ValueError("rotation axis must be non-zero")
    return rotvec_to_matrix(a / n * angle)


def is_rotation(rotation: ArrayLike, tol: float = 1e-6) -> bool:
    """True when the matrix is orthonormal with determinant +1."""
    R = np.asarray(rotation, dtype=np.float64)
    if R.shape != (3, 3) or not np.all(np.isfinite(R)):
        return False
    return bool(np.allclose(R.T @ R, np.eye(3), atol=tol) and abs(np.linalg.det(R) - 1) < tol)


def rotation_angle_between(a: ArrayLike, b: ArrayLike) -> float:
    """Geodesic angle in radians between two rotation matrices."""
    Ra = np.asarray(a, dtype=np.float64)
    Rb = np.asarray(b, dtype=np.float64)
    c = (np.trace(Ra.T @ Rb) - 1.0) / 2.0
    return float(np.arccos(np.clip(c, -1.0, 1.0)))


def look_at(eye: ArrayLike, target: ArrayLike, up: ArrayLike = (0.0, 1.0, 0.0)) -> Matrix:
    """``world_from_camera`` for an optical frame (z forward, x right, y down) at ``eye``
    looking at ``target``. ``up`` is a world direction that should appear up in the image."""
    e = np.asarray(eye, dtype=np.float64)
    z = np.asarray(target, dtype=np.float64) - e
    z /= np.linalg.norm(z)
    u = np.asarray(up, dtype=np.float64)
    x = np.cross(z, -u)
    if np.linalg.norm(x) < 1e-9:
        raise ValueError("look_at: 'up' is parallel to the viewing direction")
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return make_transform(np.column_stack([x, y, z]), e)
