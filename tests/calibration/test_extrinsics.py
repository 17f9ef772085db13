"""Fixed camera to base: board views at known poses, touched points (3D and pixels), bad input."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from app.errors import InputError
from calibration.boards import Chessboard, detect_chessboard, pixel_grid_rays, render_chessboard
from calibration.camera import CameraModel
from calibration.extrinsics import (
    fixed_from_board_views,
    fixed_from_pixels,
    fixed_from_points,
    load_fixed_file,
)
from calibration.point_set import transform_error
from calibration.se3 import invert, look_at, make_transform, rotvec_to_matrix, transform_points

CAMERA = CameraModel(
    width=640,
    height=480,
    camera_matrix=np.array([[900.0, 0, 318.0], [0, 900.0, 242.0], [0, 0, 1]]),
    distortion=np.array([-0.08, 0.03, 0.0, 0.0, 0.0]),
    name="fixed",
)
# The paper's cell: the fixed camera at (500, -500, 600) mm looking at the table.
BASE_FROM_CAMERA = look_at([0.5, -0.5, 0.6], [0.45, -0.1, 0.0], up=[0.0, 1.0, 0.0])
BOARD = Chessboard(9, 6, 0.025)


def _board_poses() -> list[np.ndarray]:
    """The board clamped at three measured places on the table, one of them tilted."""
    return [
        make_transform(rotvec_to_matrix([np.pi, 0, 0.1]), [0.35, -0.05, 0.0]),
        make_transform(rotvec_to_matrix([np.pi, 0, -0.3]), [0.45, -0.15, 0.0]),
        make_transform(rotvec_to_matrix([np.pi + 0.3, 0.1, 0.0]), [0.40, -0.10, 0.03]),
    ]


def test_board_views_round_trip() -> None:
    rng = np.random.default_rng(0)
    views = []
    rays = pixel_grid_rays(CAMERA, 2)  # the same for every view: computed once
    for i, base_from_board in enumerate(_board_poses()):
        image = render_chessboard(
            CAMERA, invert(BASE_FROM_CAMERA) @ base_from_board, BOARD, supersample=2, rays=rays
        )
        noisy = np.clip(image + rng.normal(0, 2.0, image.shape), 0, 255).astype(np.uint8)
        corners = detect_chessboard(noisy, BOARD)
        assert corners is not None
        views.append((f"v{i}", corners, base_from_board))
    result = fixed_from_board_views(CAMERA, BOARD, views)
    deg, m = transform_error(result.base_from_camera, BASE_FROM_CAMERA)
    assert deg < 0.05 and m < 1e-3
    assert result.rms < 0.5
    assert set(result.per_view) == {"v0", "v1", "v2"}
    summary = result.summary()
    assert summary["method"] == "board_views" and "rms_px" in summary


def test_points_3d_round_trip() -> None:
    rng = np.random.default_rng(1)
    base = rng.uniform([0.3, -0.3, 0.0], [0.6, 0.1, 0.1], (8, 3))
    cam = transform_points(invert(BASE_FROM_CAMERA), base) + rng.normal(0, 2e-4, (8, 3))
    result = fixed_from_points(base, cam)
    deg, m = transform_error(result.base_from_camera, BASE_FROM_CAMERA)
    assert deg < 0.1 and m < 1e-3 and result.method == "point_pairs_3d"


def test_points_pixels_round_trip() -> None:
    rng = np.random.default_rng(2)
    base = rng.uniform([0.3, -0.3, 0.0], [0.6, 0.1, 0.1], (10, 3))
    pixels = CAMERA.project(transform_points(invert(BASE_FROM_CAMERA), base))
    result = fixed_from_pixels(CAMERA, base, pixels + rng.normal(0, 0.2, pixels.shape))
    deg, m = transform_error(result.base_from_camera, BASE_FROM_CAMERA)
    assert deg < 0.1 and m < 2e-3 and result.rms < 0.5


def test_collinear_touched_points_raise() -> None:
    base = np.outer(np.linspace(0, 0.3, 5), [1.0, 0.5, 0.0]) + np.array([0.3, -0.2, 0.0])
    pixels = CAMERA.project(transform_points(invert(BASE_FROM_CAMERA), base))
    with pytest.raises(InputError, match="collinear"):
        fixed_from_pixels(CAMERA, base, pixels)
    with pytest.raises(InputError, match="at least 4"):
        fixed_from_pixels(CAMERA, base[:3], pixels[:3])
    with pytest.raises(InputError, match="collinear"):
        fixed_from_points(base, base)


def test_no_views_raise() -> None:
    with pytest.raises(InputError, match="board_views"):
        fixed_from_board_views(CAMERA, BOARD, [])


def test_input_file_forms(tmp_path: Path) -> None:
    views = tmp_path / "views.yaml"
    views.write_text(
        "board_views:\n  - {image: a.png, base_from_board: [0.4, 0, 0, 3.14159, 0, 0]}\n"
    )
    parsed = load_fixed_file(views)
    image, T = parsed["board_views"][0]
    assert image == tmp_path / "a.png" and T.shape == (4, 4)

    pairs = tmp_path / "pairs.json"
    pairs.write_text('{"point_pairs": [{"base": [0, 0, 0], "pixel": [10, 20]}]}')
    _, cam, pix = load_fixed_file(pairs)["point_pairs"]
    assert cam is None and pix.shape == (1, 2)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("a: [", "could not parse"),
        ("other: 1\n", "expected a mapping with 'board_views' or 'point_pairs'"),
        ("board_views: []\npoint_pairs: []\n", "got both"),
        (
            "board_views: [{image: a.png}]\n",
            r"board_views\[0\]: expected \{image, base_from_board\}",
        ),
        (
            "board_views: [{image: a.png, base_from_board: [1, 2]}]\n",
            r"board_views\[0\]\.base_from_board",
        ),
        ("point_pairs: [{base: [0, 0, 0]}]\n", r"point_pairs\[0\]"),
        ("point_pairs: [{base: [0, 0, 0], camera: [1, x, 2]}]\n", r"point_pairs\[0\]\.camera"),
        (
            "point_pairs: [{base: [0, 0, 0], camera: [1, 1, 2]},"
            " {base: [0, 0, 0], pixel: [1, 2]}]\n",
            "'camera' in every pair",
        ),
    ],
)
def test_malformed_input_files(tmp_path: Path, text: str, match: str) -> None:
    path = tmp_path / "in.yaml"
    path.write_text(text)
    with pytest.raises(InputError, match=match) as info:
        load_fixed_file(path)
    assert str(path) in str(info.value) and "\n" not in str(info.value)


def test_missing_input_file(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="not found"):
        load_fixed_file(tmp_path / "nope.yaml")


@pytest.mark.parametrize("size", [(8, 6), (7, 5), (7, 7)])
def test_symmetric_boards_are_refused_for_pose_work(size: tuple[int, int]) -> None:
    with pytest.raises(InputError, match="one odd and one even"):
        Chessboard(*size, 0.02).require_oriented()
    Chessboard(9, 6, 0.02).require_oriented()  # the unambiguous kind passes
