"""Pinhole camera with plumb_bob (Brown–Conrady) distortion: projection and back-projection.

Frames: the camera's optical frame has z forward, x right, y down (OpenCV/ROS). Pixel
coordinates are ``[u, v]`` with the centre of the top-left pixel at (0, 0).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from app.errors import InputError
from calibration.se3 import transform_points, transform_vectors

Array = NDArray[np.float64]


@dataclass(frozen=True)
class CameraModel:
    """Intrinsics, distortion and (optionally) where the camera is mounted.

    ``base_from_camera`` is set for a fixed camera, ``flange_from_camera`` for a wrist camera.
    """

    width: int
    height: int
    camera_matrix: Array  # (3, 3) K
    distortion: Array = field(default_factory=lambda: np.zeros(5))  # (5,) k1 k2 p1 p2 k3
    name: str = "camera"
    base_from_camera: Array | None = None
    flange_from_camera: Array | None = None

    def __post_init__(self) -> None:
        K = np.asarray(self.camera_matrix, dtype=np.float64).reshape(3, 3)
        d = np.zeros(5)
        given = np.asarray(self.distortion, dtype=np.float64).ravel()
        d[: min(5, given.size)] = given[:5]
        object.__setattr__(self, "camera_matrix", K)
        object.__setattr__(self, "distortion", d)
        for name in ("base_from_camera", "flange_from_camera"):
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, np.asarray(value, dtype=np.float64).reshape(4, 4))

    @property
    def fx(self) -> float:
        return float(self.camera_matrix[0, 0])

    @property
    def fy(self) -> float:
        return float(self.camera_matrix[1, 1])

    @property
    def cx(self) -> float:
        return float(self.camera_matrix[0, 2])

    @property
    def cy(self) -> float:
        return float(self.camera_matrix[1, 2])

    @property
    def size(self) -> tuple[int, int]:
        """(width, height) in pixels."""
        return (self.width, self.height)

    def with_pose(
        self,
        base_from_camera: ArrayLike | None = None,
        flange_from_camera: ArrayLike | None = None,
    ) -> CameraModel:
        return replace(
            self,
            base_from_camera=None if base_from_camera is None else np.asarray(base_from_camera),
            flange_from_camera=(
                None if flange_from_camera is None else np.asarray(flange_from_camera)
            ),
        )

    # --- normalized image plane <-> pixels -------------------------------------------------

    def distort_normalized(self, xy: ArrayLike) -> Array:
        """Ideal normalized coordinates (*, 2) to distorted normalized coordinates."""
        p = np.asarray(xy, dtype=np.float64)
        k1, k2, p1, p2, k3 = self.distortion
        x, y = p[..., 0], p[..., 1]
        r2 = x * x + y * y
        radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
        xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
        yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
        return np.stack([xd, yd], axis=-1)

    def undistort_normalized(self, xy_distorted: ArrayLike, iterations: int = 20) -> Array:
        """Inverse of :meth:`distort_normalized` by fixed-point iteration (as OpenCV does,
        with more iterations: OpenCV's default 5 leaves ~0.1 px at the corners of a
        k1 = -0.09 lens)."""
        pd = np.asarray(xy_distorted, dtype=np.float64)
        if not np.any(self.distortion):
            return pd.copy()
        k1, k2, p1, p2, k3 = self.distortion
        x, y = pd[..., 0].copy(), pd[..., 1].copy()
        for _ in range(iterations):
            r2 = x * x + y * y
            radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
            dx = 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
            dy = p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
            x = (pd[..., 0] - dx) / radial
            y = (pd[..., 1] - dy) / radial
        return np.stack([x, y], axis=-1)

    def normalized_to_pixels(self, xy: ArrayLike) -> Array:
        p = np.asarray(xy, dtype=np.float64)
        u = self.fx * p[..., 0] + self.camera_matrix[0, 1] * p[..., 1] + self.cx
        v = self.fy * p[..., 1] + self.cy
        return np.stack([u, v], axis=-1)

    def pixels_to_normalized(self, uv: ArrayLike) -> Array:
        p = np.asarray(uv, dtype=np.float64)
        y = (p[..., 1] - self.cy) / self.fy
        x = (p[..., 0] - self.cx - self.camera_matrix[0, 1] * y) / self.fx
        return np.stack([x, y], axis=-1)

    # --- 3D <-> pixels ---------------------------------------------------------------------

    def project(self, points_camera: ArrayLike) -> Array:
        """Project camera-frame points (*, 3) to distorted pixels (*, 2).

        Points at or behind the camera (z <= 0) give NaN.
        """
        p = np.asarray(points_camera, dtype=np.float64)
        z = p[..., 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            xy = p[..., :2] / z[..., None]
        xy[z <= 0] = np.nan
        return self.normalized_to_pixels(self.distort_normalized(xy))

    def project_base(self, points_base: ArrayLike) -> Array:
        """Project base-frame points through ``base_from_camera``."""
        if self.base_from_camera is None:
            raise ValueError(f"camera '{self.name}' has no base_from_camera")
        camera_from_base = np.linalg.inv(self.base_from_camera)
        return self.project(transform_points(camera_from_base, points_base))

    def pixel_rays(self, uv: ArrayLike) -> Array:
        """Unit ray directions (*, 3) in the camera frame for distorted pixels (*, 2)."""
        xy = self.undistort_normalized(self.pixels_to_normalized(uv))
        rays = np.concatenate([xy, np.ones((*xy.shape[:-1], 1))], axis=-1)
        out: Array = rays / np.linalg.norm(rays, axis=-1, keepdims=True)
        return out

    def undistort_pixels(self, uv: ArrayLike) -> Array:
        """Distorted pixels to the pixels an ideal (distortion-free) camera with the same K
        would see."""
        return self.normalized_to_pixels(self.undistort_normalized(self.pixels_to_normalized(uv)))

    def distort_pixels(self, uv_ideal: ArrayLike) -> Array:
        """Ideal (undistorted) pixels to the distorted pixels this camera records."""
        return self.normalized_to_pixels(
            self.distort_normalized(self.pixels_to_normalized(uv_ideal))
        )

    def undistort_image(self, image: NDArray[np.uint8]) -> NDArray[np.uint8]:
        """Resample an image to the ideal pinhole camera with the same K."""
        if not np.any(self.distortion):
            return image
        map_x, map_y = self.undistort_maps()
        out = np.asarray(cv2.remap(image, map_x, map_y, cv2.INTER_LINEAR), dtype=np.uint8)
        return out

    def undistort_maps(self) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
        """cv2.remap maps from ideal pixels to distorted source pixels."""
        mx, my = cv2.initUndistortRectifyMap(
            self.camera_matrix, self.distortion, None, self.camera_matrix, self.size, cv2.CV_32FC1
        )
        return np.asarray(mx, dtype=np.float32), np.asarray(my, dtype=np.float32)


def intersect_rays_with_plane(
    origins: ArrayLike, directions: ArrayLike, plane_point: ArrayLike, plane_normal: ArrayLike
) -> Array:
    """Points where rays (*, 3) meet a plane; NaN where a ray is parallel or points away."""
    o = np.asarray(origins, dtype=np.float64)
    d = np.asarray(directions, dtype=np.float64)
    n = np.asarray(plane_normal, dtype=np.float64)
    q = np.asarray(plane_point, dtype=np.float64)
    denom = d @ n
    with np.errstate(divide="ignore", invalid="ignore"):
        t = ((q - o) @ n) / denom
    bad = ~np.isfinite(t) | (t <= 0) | (np.abs(denom) < 1e-12)
    points: Array = o + t[..., None] * d
    points[bad] = np.nan
    return points


def back_project_to_plane(
    camera: CameraModel,
    uv: ArrayLike,
    world_from_camera: ArrayLike,
    plane_z: float,
) -> Array:
    """Distorted pixels (*, 2) onto the plane z = ``plane_z`` of the world frame.

    ``world_from_camera`` is ``base_from_camera`` for the fixed camera or
    ``base_from_flange @ flange_from_camera`` for the wrist camera. Raises InputError when any
    ray cannot reach the plane (parallel to it, or the plane is behind the camera).
    """
    T = np.asarray(world_from_camera, dtype=np.float64)
    rays_world = transform_vectors(T, camera.pixel_rays(uv))
    origins = np.broadcast_to(T[:3, 3], rays_world.shape)
    points = intersect_rays_with_plane(origins, rays_world, (0.0, 0.0, plane_z), (0.0, 0.0, 1.0))
    if np.any(~np.isfinite(points)):
        raise InputError(
            f"plane z = {plane_z:.4f} m: the camera's rays cannot reach it "
            f"(camera at z = {T[2, 3]:.4f} m, looking {'down' if T[2, 2] < 0 else 'up'})"
        )
    return points
