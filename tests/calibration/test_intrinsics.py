"""Intrinsics: OpenCV's stored result on its own sample set, synthetic round trips, bad input."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml

from app.errors import InputError
from calibration.boards import (
    CharucoBoard,
    Chessboard,
    detect_chessboard,
    parse_board,
    parse_charuco,
    project_board,
    render_charuco,
)
from calibration.capture import SimCalibrationStation, default_station, render_board_views
from calibration.intrinsics import (
    calibrate_intrinsics,
    coverage_fraction,
    coverage_image,
    flag_names,
    parse_flags,
)

Views = tuple[SimCalibrationStation, list[tuple[np.ndarray, np.ndarray]]]
LEFT = [f"left{i:02d}.jpg" for i in [*range(1, 10), 11, 12, 13, 14]]


def _stored(external: Path) -> dict[str, np.ndarray]:
    text = (external / "opencv_calib_left_images" / "left_intrinsics.yml").read_text()
    # OpenCV's FileStorage YAML: drop the %YAML directive and the !!opencv-matrix tags.
    text = "\n".join(line for line in text.splitlines() if not line.startswith("%YAML"))
    data = yaml.safe_load(text.replace("!!opencv-matrix", ""))
    return {
        "K": np.array(data["camera_matrix"]["data"]).reshape(3, 3),
        "dist": np.array(data["distortion_coefficients"]["data"]),
        "rms": np.array(data["avg_reprojection_error"]),
        "per_view": np.array(data["per_view_reprojection_errors"]["data"]),
        "flags": np.array(data["flags"]),
    }


def test_opencv_sample_matches_stored_result(external: Path) -> None:
    stored = _stored(external)
    folder = external / "opencv_calib_left_images" / "images"
    images = [(n, cv2.imread(str(folder / n), cv2.IMREAD_GRAYSCALE)) for n in LEFT]
    flags = parse_flags(["FIX_ASPECT_RATIO"])
    assert flags == int(stored["flags"])  # the stored run's flags = 2
    result = calibrate_intrinsics(images, Chessboard(9, 6, 0.025), flags=flags)
    K = result.camera.camera_matrix
    for got, want in [
        (K[0, 0], stored["K"][0, 0]),
        (K[1, 1], stored["K"][1, 1]),
        (K[0, 2], stored["K"][0, 2]),
        (K[1, 2], stored["K"][1, 2]),
        (result.rms_px, float(stored["rms"])),
    ]:
        assert abs(got - want) / abs(want) < 0.005
    # Tighter than the issue asks: the fresh run agrees to ~1e-3 (OpenCV's NOTES).
    assert abs(K[0, 0] - 535.9157) / 535.9157 < 1e-3
    assert K[0, 0] == pytest.approx(K[1, 1])
    per_view = np.array([v.rms_px for v in result.views])
    assert np.max(np.abs(per_view - stored["per_view"])) < 0.01
    assert result.rejected == []
    assert result.suspect_views() == ["left02.jpg"]  # stored per-view error 1.18 px


def test_without_the_flag_fx_and_fy_differ(external: Path) -> None:
    folder = external / "opencv_calib_left_images" / "images"
    images = [(n, cv2.imread(str(folder / n), cv2.IMREAD_GRAYSCALE)) for n in LEFT]
    result = calibrate_intrinsics(images, Chessboard(9, 6, 0.025), flags=0)
    assert result.camera.fx != pytest.approx(result.camera.fy, abs=1e-3)


@pytest.fixture(scope="module")
def synthetic_views() -> tuple[SimCalibrationStation, list[tuple[np.ndarray, np.ndarray]]]:
    station = default_station(seed=11, image_noise=1.0)
    station.supersample = 2
    return station, render_board_views(station, 8)


def test_synthetic_round_trip_recovers_the_camera(synthetic_views: Views) -> None:
    station, views = synthetic_views
    images = [(f"v{i}", img) for i, (_, img) in enumerate(views)]
    result = calibrate_intrinsics(images, station.board)
    truth = station.camera
    assert result.camera.fx == pytest.approx(truth.fx, rel=5e-3)
    assert result.camera.fy == pytest.approx(truth.fy, rel=5e-3)
    assert result.camera.cx == pytest.approx(truth.cx, abs=3.0)
    assert result.camera.cy == pytest.approx(truth.cy, abs=3.0)
    assert result.rms_px < 0.5
    # Detected corners lie within half a pixel of the renderer's truth.
    T, image = views[0]
    corners = detect_chessboard(image, station.board)
    assert corners is not None
    assert np.max(np.linalg.norm(corners - project_board(truth, T, station.board), axis=1)) < 0.5
    picture = coverage_image(result)
    assert picture.shape == (truth.height, truth.width, 3)
    assert 0.1 < coverage_fraction(result) <= 1.0


def test_views_without_the_board_are_rejected_not_fatal(synthetic_views: Views) -> None:
    station, views = synthetic_views
    blank = np.full((station.camera.height, station.camera.width), 128, np.uint8)
    images = [(f"v{i}", img) for i, (_, img) in enumerate(views[:4])] + [("blank.png", blank)]
    result = calibrate_intrinsics(images, station.board)
    assert result.rejected == ["blank.png"]
    assert len(result.views) == 4
    assert result.summary()["rejected"] == ["blank.png"]


def test_too_few_views_raise(synthetic_views: Views) -> None:
    station, views = synthetic_views
    blank = np.zeros((station.camera.height, station.camera.width), np.uint8)
    images = [("a", views[0][1]), ("b", views[1][1]), ("blank.png", blank)]
    with pytest.raises(InputError, match=r"at least 3 views.*blank\.png"):
        calibrate_intrinsics(images, station.board)


def test_images_of_different_sizes_raise() -> None:
    images = [("a.png", np.zeros((480, 640), np.uint8)), ("b.png", np.zeros((240, 320), np.uint8))]
    with pytest.raises(InputError, match=r"b\.png: expected the image size"):
        calibrate_intrinsics(images, Chessboard(9, 6, 0.025))


def test_flags_parse_and_reject_unknown() -> None:
    assert parse_flags(["fix-aspect-ratio,ZERO_TANGENT_DIST"]) == (
        cv2.CALIB_FIX_ASPECT_RATIO | cv2.CALIB_ZERO_TANGENT_DIST
    )
    assert parse_flags(["CALIB_FIX_K3"]) == cv2.CALIB_FIX_K3
    assert flag_names(cv2.CALIB_FIX_ASPECT_RATIO) == ["FIX_ASPECT_RATIO"]
    with pytest.raises(InputError, match="--flags"):
        parse_flags(["RATIONAL_MODEL"])


@pytest.mark.parametrize("text", ["9-6", "9x", "x6", "nine"])
def test_bad_board_text_raises(text: str) -> None:
    with pytest.raises(InputError, match="--board"):
        parse_board(text, 0.025)


def test_bad_square_raises() -> None:
    with pytest.raises(InputError, match="square"):
        parse_board("9x6", 0.0)


def _charuco_views(board: CharucoBoard, K: np.ndarray) -> list[tuple[str, np.ndarray]]:
    """Views from varied poses; the last sees the board only partly, which ChArUco still uses."""
    from calibration.se3 import invert, look_at

    centre = np.array([board.squares_x * board.square / 2, board.squares_y * board.square / 2, 0])
    eyes = [(0.0, 0.0), (0.12, 0.0), (-0.1, 0.08), (0.0, -0.12), (0.09, 0.09), (0.05, -0.06)]
    views = []
    for i, (dx, dy) in enumerate(eyes):
        eye = centre + np.array([dx, dy, -0.32])
        aim = centre + (np.array([0.07, 0.0, 0.0]) if i == len(eyes) - 1 else 0.0)
        camera_from_board = invert(look_at(eye, aim, up=[0.3 * i, -1.0, 0.0]))
        views.append((f"charuco{i}", render_charuco(board, K, camera_from_board, (640, 480))))
    return views


def test_charuco_round_trip_with_partial_views() -> None:
    board = CharucoBoard(7, 5, 0.03, 0.022)
    K = np.array([[700.0, 0, 325.0], [0, 700.0, 236.0], [0, 0, 1]])
    views = _charuco_views(board, K)
    result = calibrate_intrinsics(views, board, flags=parse_flags(["ZERO_TANGENT_DIST", "FIX_K3"]))
    assert result.camera.fx == pytest.approx(700.0, rel=5e-3)
    assert result.camera.fy == pytest.approx(700.0, rel=5e-3)
    assert result.camera.cx == pytest.approx(325.0, abs=3.0)
    assert result.camera.cy == pytest.approx(236.0, abs=3.0)
    assert len(result.views) == 6 and result.rms_px < 0.5
    assert len(result.views[-1].corners) < len(board.object_points())  # a partial view counted
    assert result.summary()["board"]["type"] == "charuco"


def test_charuco_arguments_are_checked() -> None:
    with pytest.raises(InputError, match="--marker"):
        CharucoBoard(7, 5, 0.03, 0.04)
    with pytest.raises(InputError, match="--dictionary"):
        CharucoBoard(7, 5, 0.03, 0.02, "DICT_NOPE")
    with pytest.raises(InputError, match="--charuco"):
        parse_charuco("7by5", 0.03, 0.02, "DICT_4X4_50")
