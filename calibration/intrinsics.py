"""Camera intrinsics from chessboard views (OpenCV ``calibrateCamera``).

Views where the board is not found are rejected and listed, not fatal, as long as at least
:data:`MIN_VIEWS` good views remain. The result carries per-view RMS reprojection errors and the
board pose in each view, and :func:`coverage_image` draws where the detected corners fell over the
image frame — a calibration whose corners never reach the image corners extrapolates the
distortion there.

Flags are OpenCV's ``CALIB_*`` names without the prefix (``FIX_ASPECT_RATIO``, ``ZERO_TANGENT_DIST``
…). OpenCV's stored result for its sample ``left*.jpg`` set used ``FIX_ASPECT_RATIO`` (flags = 2)
with aspect ratio 1: fx = fy.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import cv2
import numpy as np
from numpy.typing import NDArray

from app.errors import InputError
from calibration.boards import Board
from calibration.camera import CameraModel
from calibration.se3 import make_transform, rotvec_to_matrix

Array = NDArray[np.float64]
Image = NDArray[np.uint8]

MIN_VIEWS = 3

# The flags a plumb_bob camera file can hold (5 coefficients): rational/thin-prism/tilted
# models would need more than the camera file stores, so they are not offered.
FLAGS: dict[str, int] = {
    "FIX_ASPECT_RATIO": cv2.CALIB_FIX_ASPECT_RATIO,
    "FIX_PRINCIPAL_POINT": cv2.CALIB_FIX_PRINCIPAL_POINT,
    "ZERO_TANGENT_DIST": cv2.CALIB_ZERO_TANGENT_DIST,
    "FIX_FOCAL_LENGTH": cv2.CALIB_FIX_FOCAL_LENGTH,
    "FIX_K1": cv2.CALIB_FIX_K1,
    "FIX_K2": cv2.CALIB_FIX_K2,
    "FIX_K3": cv2.CALIB_FIX_K3,
    "USE_INTRINSIC_GUESS": cv2.CALIB_USE_INTRINSIC_GUESS,
}


def parse_flags(names: Sequence[str], field_name: str = "--flags") -> int:
    """``["FIX_ASPECT_RATIO", "zero-tangent-dist"]`` (or comma-separated) to an OpenCV bitmask."""
    value = 0
    for item in names:
        for raw in str(item).split(","):
            key = raw.strip().upper().replace("-", "_")
            key = key.removeprefix("CALIB_")
            if not key:
                continue
            if key not in FLAGS:
                raise InputError(
                    f"{field_name}: expected one of {', '.join(sorted(FLAGS))}, got {raw.strip()!r}"
                )
            value |= FLAGS[key]
    return value


def flag_names(flags: int) -> list[str]:
    return [name for name, bit in FLAGS.items() if flags & bit]


@dataclass(frozen=True)
class View:
    """One accepted view: its name, detected corners and the board's pose in the camera."""

    name: str
    corners: Array  # (N, 2) pixels
    object_points: Array  # (N, 3) the same corners in the board frame
    camera_from_board: Array  # (4, 4)
    rms_px: float


@dataclass(frozen=True)
class IntrinsicsResult:
    camera: CameraModel
    rms_px: float  # OpenCV's overall RMS reprojection error
    views: list[View]
    rejected: list[str]  # names of views where the board was not found
    flags: int
    board: Board
    image_size: tuple[int, int] = field(default=(0, 0))  # (width, height)

    def suspect_views(self, factor: float = 3.0) -> list[str]:
        """Views whose RMS is over ``factor`` times the median: a blurred or misdetected
        board; recalibrating without them is worth a try (OpenCV's left02.jpg is one)."""
        rms = np.array([v.rms_px for v in self.views])
        if rms.size < 3:
            return []
        limit = factor * float(np.median(rms))
        return [v.name for v in self.views if v.rms_px > limit]

    def summary(self) -> dict[str, object]:
        """The JSON the CLI prints."""
        return {
            "rms_px": self.rms_px,
            "views_used": len(self.views),
            "per_view_rms_px": {v.name: v.rms_px for v in self.views},
            "suspect_views": self.suspect_views(),
            "rejected": self.rejected,
            "fx": self.camera.fx,
            "fy": self.camera.fy,
            "cx": self.camera.cx,
            "cy": self.camera.cy,
            "dist": self.camera.distortion.tolist(),
            "image_size": list(self.image_size),
            "flags": flag_names(self.flags),
            "board": self.board.describe(),
        }


Detection = tuple[str, Array, Array]  # (view name, object points (N, 3), pixels (N, 2))


def detect_views(
    images: Sequence[tuple[str, Image]], board: Board
) -> tuple[list[Detection], list[str], tuple[int, int]]:
    """Detect the board in each image: accepted (name, object points, pixels), rejected
    names, and the image size (w, h).

    All images must have the same size: one camera file describes one sensor mode.
    """
    found: list[Detection] = []
    rejected: list[str] = []
    size: tuple[int, int] | None = None
    for name, image in images:
        h, w = image.shape[:2]
        if size is None:
            size = (w, h)
        elif (w, h) != size:
            raise InputError(
                f"{name}: expected the image size of the first image {size[0]}x{size[1]}, "
                f"got {w}x{h}"
            )
        detected = board.detect_points(image)
        if detected is None:
            rejected.append(name)
        else:
            found.append((name, detected[0], detected[1]))
    if size is None:
        raise InputError("images: expected at least one image, got none")
    return found, rejected, size


def calibrate_intrinsics(
    images: Sequence[tuple[str, Image]],
    board: Board,
    flags: int = 0,
    aspect_ratio: float = 1.0,
    camera_name: str = "camera",
    min_views: int = MIN_VIEWS,
) -> IntrinsicsResult:
    """Calibrate from named images; InputError when fewer than ``min_views`` show the board."""
    found, rejected, size = detect_views(images, board)
    return calibrate_from_corners(
        found, board, size, flags, aspect_ratio, camera_name, rejected, min_views
    )


def calibrate_from_corners(
    found: Sequence[Detection],
    board: Board,
    size: tuple[int, int],
    flags: int = 0,
    aspect_ratio: float = 1.0,
    camera_name: str = "camera",
    rejected: Sequence[str] = (),
    min_views: int = MIN_VIEWS,
) -> IntrinsicsResult:
    """``calibrateCamera`` on already-detected views (name, object points, pixels)."""
    if len(found) < min_views:
        detail = f"; board not found in: {', '.join(rejected)}" if rejected else ""
        raise InputError(
            f"images: expected at least {min_views} views with the {board.label} board found, "
            f"got {len(found)}{detail}"
        )
    if not (np.isfinite(aspect_ratio) and aspect_ratio > 0):
        raise InputError(f"--aspect-ratio: expected fx/fy > 0, got {aspect_ratio}")
    object_points = [o.astype(np.float32).reshape(-1, 1, 3) for _, o, _ in found]
    image_points = [c.astype(np.float32).reshape(-1, 1, 2) for _, _, c in found]
    # With FIX_ASPECT_RATIO OpenCV keeps the initial fx/fy ratio, so K0 carries it.
    K0 = np.eye(3)
    K0[0, 0] = aspect_ratio
    try:
        rms, K_cv, dist_cv, rvecs, tvecs = cv2.calibrateCamera(
            object_points, image_points, size, K0, None, flags=flags
        )
    except cv2.error as exc:
        raise InputError(
            f"images: OpenCV could not calibrate from these views ({exc.msg})"
        ) from None
    K: Array = np.asarray(K_cv, dtype=np.float64)
    dist: Array = np.asarray(dist_cv, dtype=np.float64).ravel()[:5]
    if not (np.all(np.isfinite(K)) and np.all(np.isfinite(dist))):
        raise InputError("images: calibration diverged (non-finite result); add varied views")
    views: list[View] = []
    for (name, obj, corners), rvec, tvec in zip(found, rvecs, tvecs, strict=True):
        projected, _ = cv2.projectPoints(obj, rvec, tvec, K, dist)
        err = projected.reshape(-1, 2).astype(np.float64) - corners
        views.append(
            View(
                name=name,
                corners=corners,
                object_points=obj,
                camera_from_board=make_transform(
                    rotvec_to_matrix(np.asarray(rvec).ravel()), np.asarray(tvec).ravel()
                ),
                rms_px=float(np.sqrt(np.mean(np.sum(err**2, axis=1)))),
            )
        )
    camera = CameraModel(
        width=size[0], height=size[1], camera_matrix=K, distortion=dist, name=camera_name
    )
    return IntrinsicsResult(
        camera=camera,
        rms_px=float(rms),
        views=views,
        rejected=list(rejected),
        flags=flags,
        board=board,
        image_size=size,
    )


def coverage_image(result: IntrinsicsResult) -> Image:
    """A BGR picture of the image frame with every view's detected corners and their hull.

    Each view gets its own colour; empty regions show where the calibration has no data.
    """
    w, h = result.image_size
    canvas = np.full((h, w, 3), 255, dtype=np.uint8)
    # A 4x4 grid of faint lines: judging "are the corners covered" is easier against it.
    for k in range(1, 4):
        cv2.line(canvas, (k * w // 4, 0), (k * w // 4, h - 1), (225, 225, 225), 1)
        cv2.line(canvas, (0, k * h // 4), (w - 1, k * h // 4), (225, 225, 225), 1)
    n = max(1, len(result.views))
    for i, view in enumerate(result.views):
        hue = int(180 * i / n)
        colour = cv2.cvtColor(np.array([[[hue, 220, 200]]], dtype=np.uint8), cv2.COLOR_HSV2BGR)[
            0, 0
        ]
        bgr = (int(colour[0]), int(colour[1]), int(colour[2]))
        c = view.corners
        hull = cv2.convexHull(np.rint(c).astype(np.int32).reshape(-1, 1, 2))
        cv2.polylines(canvas, [hull], True, bgr, 1, cv2.LINE_AA)
        for u, v in c:
            cv2.circle(canvas, (round(u), round(v)), 2, bgr, -1, cv2.LINE_AA)
    text = f"{len(result.views)} views, rms {result.rms_px:.3f} px, rejected {len(result.rejected)}"
    cv2.putText(canvas, text, (8, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 1, cv2.LINE_AA)
    return canvas


def coverage_fraction(result: IntrinsicsResult, grid: int = 8) -> float:
    """Share of cells in a ``grid`` x ``grid`` division of the image that hold a corner."""
    w, h = result.image_size
    hit = np.zeros((grid, grid), dtype=bool)
    for view in result.views:
        gx = np.clip((view.corners[:, 0] / w * grid).astype(int), 0, grid - 1)
        gy = np.clip((view.corners[:, 1] / h * grid).astype(int), 0, grid - 1)
        hit[gy, gx] = True
    return float(hit.mean())
