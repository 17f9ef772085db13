"""Tool orientation from the surface normal and the travel direction (cross products)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from app.errors import InputError

Array = NDArray[np.float64]

_MIN_SIN = np.sin(np.deg2rad(10.0))  # the normal must stand at least this far off the travel


def tool_frames(
    travel: Array, normals: Array, lead_angle_rad: float = 0.0, tilt_angle_rad: float = 0.0
) -> Array:
    """Rotation matrices (N, 3, 3) of the TCP in the base frame; columns are x, y, z.

    z = -n (into the surface), x = the travel direction made perpendicular to z,
    y = z cross x; then the lead angle turns the tool about its y axis (positive: z leans
    towards the travel direction) and the tilt angle about its x axis.
    """
    t = travel / np.linalg.norm(travel, axis=1, keepdims=True)
    n = normals / np.linalg.norm(normals, axis=1, keepdims=True)
    z = -n
    x = t - np.einsum("ij,ij->i", t, z)[:, None] * z
    xn = np.linalg.norm(x, axis=1)
    if np.any(xn < _MIN_SIN):
        i = int(np.argmin(xn))
        raise InputError(
            f"normals[{i}]: expected a surface normal across the travel direction, got one "
            f"within {np.degrees(np.arcsin(min(float(xn[i]), 1.0))):.1f} deg of it"
        )
    x /= xn[:, None]
    y = np.cross(z, x)
    base = np.stack([x, y, z], axis=2)
    tilt = Rotation.from_euler("YX", [lead_angle_rad, tilt_angle_rad]).as_matrix()
    out: Array = base @ tilt
    return out


def rotvecs(frames: Array) -> Array:
    """UR axis-angle vectors (N, 3) of rotation matrices, kept continuous along the path.

    A rotation by angle a about k equals one by a - 2 pi about k; near a = pi the scipy result
    can flip between the two. Choosing, at each waypoint, the form nearer the previous one
    keeps the numbers smooth for anyone who interpolates or checks them.
    """
    rv = Rotation.from_matrix(frames).as_rotvec()
    for i in range(1, len(rv)):
        angle = float(np.linalg.norm(rv[i]))
        if angle < 1e-9:
            continue
        alt = rv[i] * (1.0 - 2.0 * np.pi / angle)
        if np.linalg.norm(alt - rv[i - 1]) < np.linalg.norm(rv[i] - rv[i - 1]):
            rv[i] = alt
    out: Array = rv
    return out
