"""The thesis' corner locator, step by step and nothing more: the benchmark's baseline.

1. undistort the image with the camera's intrinsics and distortion;
2. 3×3 Gaussian blur of the grey image;
3. Canny with thresholds (1 − 0.33)·median and (1 + 0.33)·median of the image;
4. standard Hough lines;
5. k-means (k = 3) on the lines' angle θ: the two frame edges and the seam;
6. each cluster averaged to one line (mean ρ, mean θ);
7. the three pairwise intersections averaged: the start point;
8. pinhole back-projection at a fixed height (here the plane z = ``plane_z``).

Deliberately kept as described (k-means on the raw θ, with its 0/π wrap; every line votes;
no geometry checks), so the benchmark shows what the robust locator adds. The Hough vote
threshold is not given in the thesis; 150 votes is used (a line of ~150 px at 1280×1024).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from app.errors import InputError, NothingFoundError
from calibration.camera import CameraModel, back_project_to_plane

Array = NDArray[np.float64]

HOUGH_VOTES = 150
MAX_LINES = 200


@dataclass(frozen=True)
class LiteralResult:
    corner_px: Array  # (2,) in the original (distorted) image
    corner_base_m: Array  # (3,)
    lines: Array  # (3, 2) the three cluster lines (rho, theta) in undistorted pixels


def _intersection(l1: Array, l2: Array) -> Array | None:
    (r1, t1), (r2, t2) = l1, l2
    A = np.array([[np.cos(t1), np.sin(t1)], [np.cos(t2), np.sin(t2)]])
    if abs(np.linalg.det(A)) < 1e-9:
        return None
    out: Array = np.linalg.solve(A, np.array([r1, r2]))
    return out


def locate_corner_literal(
    image_bgr: NDArray[np.uint8], camera: CameraModel, plane_z: float
) -> LiteralResult:
    """The thesis' Module 1. Raises NothingFoundError when fewer than three lines or
    clusters come out or the lines do not intersect."""
    if image_bgr is None or image_bgr.size == 0:
        raise InputError("image: expected a non-empty image")
    if camera.base_from_camera is None:
        raise InputError(f"camera '{camera.name}': expected base_from_camera")
    undist = cv2.undistort(image_bgr, camera.camera_matrix, camera.distortion)
    gray = cv2.cvtColor(undist, cv2.COLOR_BGR2GRAY) if undist.ndim == 3 else undist
    blurred = cv2.GaussianBlur(gray, (3, 3), 0)
    med = float(np.median(blurred))
    edges = cv2.Canny(blurred, int(max(0, (1.0 - 0.33) * med)), int(min(255, (1.0 + 0.33) * med)))
    raw = cv2.HoughLines(edges, 1, np.pi / 180, HOUGH_VOTES)
    if raw is None or len(raw) < 3:
        raise NothingFoundError("fewer than three Hough lines")
    lines = raw[:MAX_LINES, 0, :].astype(np.float64)  # (n, 2) rho, theta
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 100, 1e-3)
    cv2.setRNGSeed(0)
    _, labels, _ = cv2.kmeans(
        lines[:, 1:2].astype(np.float32), 3, None, criteria, 5, cv2.KMEANS_PP_CENTERS
    )
    labels = labels.ravel()
    means = []
    for k in range(3):
        members = lines[labels == k]
        if len(members) == 0:
            raise NothingFoundError("a k-means cluster is empty")
        means.append(members.mean(axis=0))
    mean_lines = np.array(means)
    points = []
    for i, j in ((0, 1), (0, 2), (1, 2)):
        p = _intersection(mean_lines[i], mean_lines[j])
        if p is not None:
            points.append(p)
    if not points:
        raise NothingFoundError("the cluster lines do not intersect")
    start_und = np.mean(points, axis=0)
    corner_px = camera.distort_pixels(start_und[None])[0]
    if not np.all(np.isfinite(corner_px)) or np.abs(start_und).max() > 1e5:
        raise NothingFoundError("the start point is outside the lens model")
    try:
        corner_base = back_project_to_plane(
            camera, corner_px[None], camera.base_from_camera, plane_z
        )
    except InputError:
        # the averaged intersections can land far outside the image, where the ray misses
        raise NothingFoundError("the start point's ray does not reach the plane") from None
    return LiteralResult(corner_px=corner_px, corner_base_m=corner_base[0], lines=mean_lines)
