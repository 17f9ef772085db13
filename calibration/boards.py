"""Calibration boards: chessboard geometry, corner detection, and a renderer for synthetic views.

A board is named by its inner-corner count ``COLSxROWS`` (OpenCV's ``patternSize``: 9x6 for
the OpenCV sample board) and its square size in metres. The board frame has its origin at the
first inner corner, x along a row of corners (``cols`` of them), y down the columns, z into the
board (OpenCV's object-point convention, so that ``solvePnP`` gives ``camera_from_board``).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from app.errors import InputError
from calibration.camera import CameraModel
from calibration.se3 import transform_points

Array = NDArray[np.float64]
Image = NDArray[np.uint8]

# cornerSubPix as in OpenCV's calibration sample (samples/cpp/calibration.cpp): an 11x11
# window, 30 iterations or a 0.1 px step. The stored result for OpenCV's left*.jpg set is
# reproduced with these (RMS 0.39287 vs 0.39259 stored); the tighter eps 1e-4 of newer samples
# moves that set's corners enough to give RMS 0.4088 and fx 536.11 (measured).
SUBPIX_WINDOW = (11, 11)
SUBPIX_CRITERIA = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 30, 0.1)


@dataclass(frozen=True)
class Chessboard:
    """A chessboard with ``cols`` x ``rows`` inner corners, ``square`` metres apart."""

    cols: int
    rows: int
    square: float

    def __post_init__(self) -> None:
        if self.cols < 2 or self.rows < 2:
            raise InputError(
                f"board: expected at least 2x2 inner corners, got {self.cols}x{self.rows}"
            )
        if not (np.isfinite(self.square) and self.square > 0):
            raise InputError(f"square: expected a size in metres > 0, got {self.square}")

    def require_oriented(self) -> None:
        """Pose work (fixed camera, hand-eye) needs a board frame that is the same in every
        view. With both corner counts even or both odd the pattern looks the same turned by
        180 deg (and a square one by 90 deg), so the corner order — the board frame — can
        flip between views and silently corrupt the result; one odd and one even count (9x6)
        makes the orientation unique (OpenCV's advice)."""
        if self.cols % 2 == self.rows % 2:
            raise InputError(
                f"--board: expected one odd and one even corner count for pose work, such as "
                f"9x6, got {self.cols}x{self.rows} (that pattern looks the same turned 180 deg)"
            )

    @property
    def label(self) -> str:
        return f"{self.cols}x{self.rows} chessboard"

    def describe(self) -> dict[str, object]:
        return {"type": "chessboard", "cols": self.cols, "rows": self.rows, "square_m": self.square}

    def detect_points(self, image: Image) -> tuple[Array, Array] | None:
        """(object points (N, 3), pixels (N, 2)) of the inner corners, or None."""
        corners = detect_chessboard(image, self)
        return None if corners is None else (self.object_points(), corners)

    @property
    def pattern_size(self) -> tuple[int, int]:
        return (self.cols, self.rows)

    @property
    def count(self) -> int:
        return self.cols * self.rows

    def object_points(self) -> Array:
        """Inner corners in the board frame (cols*rows, 3), in OpenCV's detection order."""
        grid = np.mgrid[0 : self.cols, 0 : self.rows].T.reshape(-1, 2).astype(np.float64)
        pts = np.zeros((self.count, 3))
        pts[:, :2] = grid * self.square
        return pts


@dataclass(frozen=True)
class CharucoBoard:
    """A ChArUco board: ``squares_x`` x ``squares_y`` squares (not inner corners), ArUco
    markers of ``marker`` metres from ``dictionary`` in the white squares (OpenCV >= 4.6
    layout). Its corners are identified by the markers, so partial views still count: the
    board need not be fully in the image, which is what fills the image corners with data.
    """

    squares_x: int
    squares_y: int
    square: float
    marker: float
    dictionary: str = "DICT_4X4_50"
    min_corners: int = 6

    def __post_init__(self) -> None:
        if self.squares_x < 3 or self.squares_y < 3:
            raise InputError(
                f"--charuco: expected at least 3x3 squares, got {self.squares_x}x{self.squares_y}"
            )
        if not (np.isfinite(self.square) and self.square > 0):
            raise InputError(f"--square: expected a size in metres > 0, got {self.square}")
        if not (np.isfinite(self.marker) and 0 < self.marker < self.square):
            raise InputError(
                f"--marker: expected a marker size in metres below the square ({self.square}), "
                f"got {self.marker}"
            )
        if not self.dictionary.startswith("DICT_") or not hasattr(cv2.aruco, self.dictionary):
            raise InputError(
                f"--dictionary: expected an ArUco dictionary such as DICT_4X4_50, got {self.dictionary!r}"
            )

    @property
    def label(self) -> str:
        return f"{self.squares_x}x{self.squares_y} ChArUco"

    def describe(self) -> dict[str, object]:
        return {
            "type": "charuco",
            "squares_x": self.squares_x,
            "squares_y": self.squares_y,
            "square_m": self.square,
            "marker_m": self.marker,
            "dictionary": self.dictionary,
        }

    def cv_board(self) -> Any:
        dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, self.dictionary))
        return cv2.aruco.CharucoBoard(
            (self.squares_x, self.squares_y), self.square, self.marker, dictionary
        )

    def object_points(self) -> Array:
        """All inner corners in the board frame, indexed by ChArUco corner id."""
        return np.asarray(self.cv_board().getChessboardCorners(), dtype=np.float64).reshape(-1, 3)

    def detect_points(self, image: Image) -> tuple[Array, Array] | None:
        """(object points, pixels) of the ChArUco corners found, or None below ``min_corners``."""
        board = self.cv_board()
        corners, ids, _, _ = cv2.aruco.CharucoDetector(board).detectBoard(to_gray(image))
        if ids is None or corners is None or len(ids) < self.min_corners:
            return None
        obj = self.object_points()[np.asarray(ids).ravel()]
        # Corners all on one line carry no information about the focal length.
        if np.linalg.matrix_rank(obj[:, :2] - obj[0, :2], tol=1e-9) < 2:
            return None
        return obj, np.asarray(corners, dtype=np.float64).reshape(-1, 2)


Board = Chessboard | CharucoBoard


def parse_charuco(text: str, square: float, marker: float, dictionary: str) -> CharucoBoard:
    """``"7x5"`` squares, square and marker sizes (m), dictionary name to a ChArUco board."""
    m = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", text)
    if not m:
        raise InputError(f"--charuco: expected SQUARESxSQUARES such as 7x5, got {text!r}")
    return CharucoBoard(int(m.group(1)), int(m.group(2)), float(square), float(marker), dictionary)


def parse_board(text: str, square: float) -> Chessboard:
    """``"9x6"`` and a square size to a :class:`Chessboard`; InputError names ``--board``."""
    m = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", text)
    if not m:
        raise InputError(f"--board: expected COLSxROWS inner corners such as 9x6, got {text!r}")
    return Chessboard(int(m.group(1)), int(m.group(2)), float(square))


def to_gray(image: Image) -> Image:
    if image.ndim == 3:
        return np.asarray(cv2.cvtColor(image, cv2.COLOR_BGR2GRAY), dtype=np.uint8)
    return image


def detect_chessboard(image: Image, board: Chessboard) -> Array | None:
    """Sub-pixel inner corners (cols*rows, 2) in pixels, or None when the board is not found.

    ``findChessboardCorners`` with adaptive thresholding and normalisation (OpenCV's defaults),
    then ``cornerSubPix`` with the window of OpenCV's calibration sample.
    """
    gray = to_gray(image)
    flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
    found, corners = cv2.findChessboardCorners(gray, board.pattern_size, None, flags)
    if not found or corners is None or len(corners) != board.count:
        return None
    refined = cv2.cornerSubPix(gray, corners, SUBPIX_WINDOW, (-1, -1), SUBPIX_CRITERIA)
    out: Array = np.asarray(refined, dtype=np.float64).reshape(-1, 2)
    return out


# --- synthetic views ------------------------------------------------------------------------


def render_chessboard(
    camera: CameraModel,
    camera_from_board: Array,
    board: Chessboard,
    margin_squares: float = 1.0,
    supersample: int = 3,
    background: int = 90,
    rays: Array | None = None,
) -> Image:
    """Render a chessboard view through ``camera`` (with its distortion), as 8-bit gray.

    Each (sub-)pixel is inverse-mapped: its ray from ``camera.pixel_rays`` (which undoes the
    lens distortion) is intersected with the board plane, and the board point's square colour
    is looked up. A white margin of ``margin_squares`` surrounds the squares, as on a printed
    board, because ``findChessboardCorners`` needs the outer squares to be bounded by white.
    Supersampling (``supersample``² rays per pixel) antialiases the edges so that sub-pixel
    corner detection sees a realistic ramp. ``rays`` lets a caller reuse the (sub-pixel) rays
    of one camera across many views.
    """
    s = int(supersample)
    if rays is None:
        rays = pixel_grid_rays(camera, s)
    R = camera_from_board[:3, :3]
    t = camera_from_board[:3, 3]
    # Board plane in camera frame: normal n = R[:, 2], through t. Ray p = lambda * d.
    n = R[:, 2]
    denom = rays @ n
    with np.errstate(divide="ignore", invalid="ignore"):
        lam = (t @ n) / denom
    hit = np.isfinite(lam) & (lam > 0)
    points_cam = rays * lam[..., None]
    # Board coordinates of the hit points: R^T (p - t).
    local = (points_cam - t) @ R  # row-vector form of R^T (p - t)
    bx = local[..., 0] / board.square + 1.0  # +1: corner 0 is the first inner corner
    by = local[..., 1] / board.square + 1.0
    nx, ny = board.cols + 1, board.rows + 1  # squares along each side
    inside = (bx >= 0) & (bx < nx) & (by >= 0) & (by < ny)
    on_paper = (
        (bx >= -margin_squares)
        & (bx < nx + margin_squares)
        & (by >= -margin_squares)
        & (by < ny + margin_squares)
    )
    dark = ((np.floor(bx) + np.floor(by)) % 2 == 0) & inside
    value = np.full(bx.shape, float(background))
    value[on_paper & hit] = 235.0
    value[dark & hit] = 20.0
    h, w = camera.height, camera.width
    image = value.reshape(h, s, w, s).mean(axis=(1, 3))
    out: Image = np.clip(np.rint(image), 0, 255).astype(np.uint8)
    return out


def pixel_grid_rays(camera: CameraModel, supersample: int = 3) -> Array:
    """Unit rays (h*s, w*s, 3) through a regular s x s grid inside every pixel.

    Laid out so that ``reshape(h, s, w, s)`` groups the samples of each pixel.
    """
    s = int(supersample)
    offsets = (np.arange(s) + 0.5) / s - 0.5
    us = (np.arange(camera.width)[:, None] + offsets[None, :]).ravel()
    vs = (np.arange(camera.height)[:, None] + offsets[None, :]).ravel()
    uu, vv = np.meshgrid(us, vs)
    uv = np.stack([uu, vv], axis=-1)
    # OpenCV's undistortPoints with the same 20 fixed-point iterations as
    # CameraModel.pixel_rays (identical to 2e-15) runs 3.4x faster on the ~1-2 M samples of a
    # supersampled frame (measured: 0.99 s vs 3.37 s for 640x480 at 2x2 on a loaded machine).
    criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 20, 1e-12)
    xy = cv2.undistortPoints(
        uv.reshape(-1, 1, 2), camera.camera_matrix, camera.distortion, None, None, None, criteria
    )
    xy = np.asarray(xy, dtype=np.float64).reshape(uv.shape)
    rays: Array = np.concatenate([xy, np.ones((*xy.shape[:-1], 1))], axis=-1)
    rays /= np.linalg.norm(rays, axis=-1, keepdims=True)
    return rays


def project_board(camera: CameraModel, camera_from_board: Array, board: Chessboard) -> Array:
    """True pixel positions (cols*rows, 2) of the inner corners: the renderer's ground truth."""
    return camera.project(transform_points(camera_from_board, board.object_points()))


def solve_board_pose(camera: CameraModel, corners: Array, board: Chessboard) -> tuple[Array, float]:
    """``camera_from_board`` (4x4) from detected corners, and the view's RMS reprojection (px).

    IPPE (the planar-target solver) gives the pose without an initial guess; Levenberg–Marquardt
    then minimises the reprojection error, which is what the corner noise model supports.
    """
    obj = board.object_points()
    img = np.asarray(corners, dtype=np.float64).reshape(-1, 1, 2)
    K, dist = camera.camera_matrix, camera.distortion
    ok, rvec, tvec = cv2.solvePnP(obj, img, K, dist, flags=cv2.SOLVEPNP_IPPE)
    if not ok:
        raise InputError("board pose: solvePnP found no pose for the detected corners")
    rvec, tvec = cv2.solvePnPRefineLM(obj, img, K, dist, rvec, tvec)
    projected, _ = cv2.projectPoints(obj, rvec, tvec, K, dist)
    err = projected.reshape(-1, 2) - img.reshape(-1, 2)
    rms = float(np.sqrt(np.mean(np.sum(err**2, axis=1))))
    R, _ = cv2.Rodrigues(rvec)
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = np.asarray(tvec, dtype=np.float64).ravel()
    return T, rms


def render_charuco(
    board: CharucoBoard,
    camera_matrix: Array,
    camera_from_board: Array,
    size: tuple[int, int],
    pixels_per_metre: float = 4000.0,
) -> Image:
    """A ChArUco view through a distortion-free pinhole camera, as 8-bit gray.

    OpenCV draws the printed board; a planar board seen by a pinhole camera is a homography
    of it, ``K [r1 r2 t]`` after mapping sheet pixels to board metres (pixel centres at +0.5).
    Outside the sheet is white paper.
    """
    s = float(pixels_per_metre)
    sheet = board.cv_board().generateImage(
        (round(board.squares_x * board.square * s), round(board.squares_y * board.square * s)),
        marginSize=0,
    )
    A = np.array([[1 / s, 0, 0.5 / s], [0, 1 / s, 0.5 / s], [0, 0, 1.0]])
    T = np.asarray(camera_from_board, dtype=np.float64)
    H = (
        np.asarray(camera_matrix, dtype=np.float64)
        @ np.column_stack([T[:3, 0], T[:3, 1], T[:3, 3]])
        @ A
    )
    out: Image = np.asarray(
        cv2.warpPerspective(sheet, H, size, flags=cv2.INTER_LINEAR, borderValue=255), dtype=np.uint8
    )
    return out
