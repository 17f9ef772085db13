"""A metric top view of the plane z = Z: one remap that undistorts the fixed camera's image
and rectifies it onto the plane of the profile's top face.

In this view the frame's top face has its true shape (outer edges at 90°, the seam at 45°,
the profile width in millimetres), so the corner can be recognised by geometry instead of by
the image's perspective-skewed angles. Anything not on that plane (side-wall bottoms and table
lines at z = 0) is mapped by the homothety about the camera's nadir described in
:func:`TopView.table_shift`, which is how wall bottoms are told from top-face edges.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from app.errors import InputError
from calibration.camera import CameraModel, back_project_to_plane, intersect_rays_with_plane
from calibration.se3 import transform_vectors

Array = NDArray[np.float64]

# The coarse stage never needs more than this much of the plane (the camera sees ~0.9 m).
_MAX_EXTENT_M = 1.6


@dataclass(frozen=True)
class TopView:
    """Grid on the plane z = ``plane_z``: column j ↔ x = x0 + j·res, row i ↔ y = y0 − i·res."""

    camera: CameraModel
    plane_z: float
    res: float  # metres per top-view pixel
    x0: float
    y0: float
    width: int
    height: int
    source_scale: float  # top-view maps index an image downscaled by this factor
    map_x: NDArray[np.float32]
    map_y: NDArray[np.float32]
    valid: NDArray[np.bool_]  # grid points that see the image (with a margin)

    @property
    def camera_centre(self) -> Array:
        assert self.camera.base_from_camera is not None
        out: Array = self.camera.base_from_camera[:3, 3].copy()
        return out

    def base_to_view(self, xy: Array) -> Array:
        p = np.asarray(xy, dtype=np.float64)
        return np.stack([(p[..., 0] - self.x0) / self.res, (self.y0 - p[..., 1]) / self.res], -1)

    def view_to_base(self, uv: Array) -> Array:
        p = np.asarray(uv, dtype=np.float64)
        return np.stack([self.x0 + p[..., 0] * self.res, self.y0 - p[..., 1] * self.res], -1)

    def nadir_view(self) -> Array:
        """The camera centre's foot point, in top-view pixels."""
        return self.base_to_view(self.camera_centre[:2])

    def table_shift(self) -> float:
        """Fraction of its distance from the nadir by which a point on the table (z = 0)
        directly below a top-face point appears shifted towards the nadir in this view:
        Z / C_z for a camera centre at height C_z (central projection onto z = Z)."""
        return float(self.plane_z / self.camera_centre[2])

    def render(self, image_small: NDArray[np.uint8]) -> NDArray[np.uint8]:
        out: NDArray[np.uint8] = cv2.remap(
            image_small, self.map_x, self.map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE
        )
        return out


_CACHE: OrderedDict[tuple[object, ...], TopView] = OrderedDict()


def _key(camera: CameraModel, plane_z: float, res: float, scale: float) -> tuple[object, ...]:
    assert camera.base_from_camera is not None
    return (
        camera.width,
        camera.height,
        camera.camera_matrix.tobytes(),
        camera.distortion.tobytes(),
        camera.base_from_camera.tobytes(),
        round(plane_z, 9),
        res,
        scale,
    )


def check_plane_reachable(camera: CameraModel, plane_z: float) -> None:
    """InputError unless the image centre's ray meets the plane in front of the camera."""
    if camera.base_from_camera is None:
        raise InputError(f"camera '{camera.name}': expected base_from_camera (a fixed camera)")
    centre = np.array([[(camera.width - 1) / 2.0, (camera.height - 1) / 2.0]])
    back_project_to_plane(camera, centre, camera.base_from_camera, plane_z)
    if camera.base_from_camera[2, 3] <= plane_z:
        raise InputError(
            f"--plane-z {plane_z:.4f} m: expected below the camera "
            f"(camera at z = {camera.base_from_camera[2, 3]:.4f} m)"
        )


def top_view(camera: CameraModel, plane_z: float, res: float, source_scale: float) -> TopView:
    """The (cached) top view of plane z = ``plane_z`` at ``res`` metres per pixel, sampling
    an image that was downscaled by ``source_scale`` (pixel centres: u_s = (u + 0.5)/s − 0.5)."""
    check_plane_reachable(camera, plane_z)
    key = _key(camera, plane_z, res, source_scale)
    hit = _CACHE.get(key)
    if hit is not None:
        _CACHE.move_to_end(key)
        return hit
    T = camera.base_from_camera
    assert T is not None
    # Footprint: the image border back-projected onto the plane (rays that miss are dropped).
    n = 64
    w, h = camera.width - 1.0, camera.height - 1.0
    t = np.linspace(0.0, 1.0, n)
    border = np.concatenate(
        [
            np.stack([t * w, np.zeros(n)], 1),
            np.stack([np.full(n, w), t * h], 1),
            np.stack([t * w, np.full(n, h)], 1),
            np.stack([np.zeros(n), t * h], 1),
        ]
    )
    rays = transform_vectors(T, camera.pixel_rays(border))
    pts = intersect_rays_with_plane(
        np.broadcast_to(T[:3, 3], rays.shape), rays, (0.0, 0.0, plane_z), (0.0, 0.0, 1.0)
    )
    centre = back_project_to_plane(camera, np.array([[w / 2, h / 2]]), T, plane_z)[0, :2]
    pts = pts[np.all(np.isfinite(pts), axis=1), :2]
    lo = np.maximum(pts.min(axis=0), centre - _MAX_EXTENT_M / 2)
    hi = np.minimum(pts.max(axis=0), centre + _MAX_EXTENT_M / 2)
    width = int(np.ceil((hi[0] - lo[0]) / res)) + 1
    height = int(np.ceil((hi[1] - lo[1]) / res)) + 1
    x0, y0 = float(lo[0]), float(hi[1])
    # The map is smooth: project a grid 4x sparser and interpolate (cv2.resize samples
    # source pixel i at destination (i + 0.5)·4 − 0.5, so the sparse grid sits there).
    f = 4
    wc, hc = -(-width // f), -(-height // f)
    jj, ii = np.meshgrid(np.arange(wc) * f + (f - 1) / 2, np.arange(hc) * f + (f - 1) / 2)
    grid = np.stack(
        [x0 + jj.ravel() * res, y0 - ii.ravel() * res, np.full(jj.size, plane_z)], axis=1
    )
    uv = camera.project_base(grid)
    us_c = ((uv[:, 0] + 0.5) / source_scale - 0.5).reshape(hc, wc)
    vs_c = ((uv[:, 1] + 0.5) / source_scale - 0.5).reshape(hc, wc)
    finite = np.isfinite(us_c) & np.isfinite(vs_c)
    us_c = np.where(finite, us_c, -1e4).astype(np.float32)
    vs_c = np.where(finite, vs_c, -1e4).astype(np.float32)
    big = (wc * f, hc * f)
    us = cv2.resize(us_c, big, interpolation=cv2.INTER_LINEAR)[:height, :width].ravel()
    vs = cv2.resize(vs_c, big, interpolation=cv2.INTER_LINEAR)[:height, :width].ravel()
    ws, hs = camera.width / source_scale, camera.height / source_scale
    margin = 2.0
    valid = (us >= margin) & (vs >= margin) & (us <= ws - 1 - margin) & (vs <= hs - 1 - margin)
    us = np.where(valid, us, -10.0)
    vs = np.where(valid, vs, -10.0)
    view = TopView(
        camera=camera,
        plane_z=float(plane_z),
        res=res,
        x0=x0,
        y0=y0,
        width=width,
        height=height,
        source_scale=source_scale,
        map_x=us.reshape(height, width).astype(np.float32),
        map_y=vs.reshape(height, width).astype(np.float32),
        valid=valid.reshape(height, width),
    )
    _CACHE[key] = view
    while len(_CACHE) > 4:
        _CACHE.popitem(last=False)
    return view
