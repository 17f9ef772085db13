from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from app.errors import InputError
from calibration.camera import CameraModel, back_project_to_plane
from calibration.camera_io import camera_to_dict, load_camera, save_camera
from calibration.se3 import (
    invert,
    look_at,
    matrix_to_pose,
    pose_to_matrix,
    transform_points,
)


def fixed_camera() -> CameraModel:
    base_from_camera = look_at([0.4, -0.1, 1.0], [0.45, 0.0, 0.0], up=(1, 0, 0))
    return CameraModel(
        width=1280,
        height=1024,
        camera_matrix=[[1450, 0, 640], [0, 1450, 512], [0, 0, 1]],
        distortion=[-0.09, 0.02, 0.0005, -0.0003, 0.0],
        name="fixed",
        base_from_camera=base_from_camera,
    )


def test_project_then_back_project_round_trip() -> None:
    cam = fixed_camera()
    rng = np.random.default_rng(0)
    pts = np.column_stack([rng.uniform(0.3, 0.6, 200), rng.uniform(-0.15, 0.15, 200)])
    pts = np.column_stack([pts, np.full(200, 0.083)])
    uv = cam.project_base(pts)
    assert np.all((uv[:, 0] > 0) & (uv[:, 0] < 1280) & (uv[:, 1] > 0) & (uv[:, 1] < 1024))
    back = back_project_to_plane(cam, uv, cam.base_from_camera, 0.083)
    assert np.max(np.abs(back - pts)) < 1e-7


def test_distortion_matches_opencv() -> None:
    import cv2

    cam = fixed_camera()
    rng = np.random.default_rng(1)
    pts = np.column_stack([rng.uniform(-0.3, 0.3, (50, 2)), rng.uniform(0.8, 1.2, 50)])
    ours = cam.project(pts)
    theirs, _ = cv2.projectPoints(pts, np.zeros(3), np.zeros(3), cam.camera_matrix, cam.distortion)
    assert np.max(np.abs(ours - theirs.reshape(-1, 2))) < 1e-8
    assert np.max(np.abs(cam.distort_pixels(cam.undistort_pixels(ours)) - ours)) < 1e-6


def test_plane_behind_camera_is_input_error() -> None:
    cam = fixed_camera()
    with pytest.raises(InputError, match="cannot reach"):
        back_project_to_plane(cam, [[640.0, 512.0]], cam.base_from_camera, 2.0)


@given(
    st.lists(st.floats(-1, 1), min_size=3, max_size=3),
    st.lists(st.floats(-np.pi * 0.99, np.pi * 0.99), min_size=3, max_size=3),
)
def test_pose_round_trip(translation: list[float], rotvec: list[float]) -> None:
    rv = np.asarray(rotvec)
    if np.linalg.norm(rv) > np.pi * 0.99:
        rv = rv / np.linalg.norm(rv) * np.pi * 0.9
    pose = np.concatenate([translation, rv])
    T = pose_to_matrix(pose)
    np.testing.assert_allclose(matrix_to_pose(T), pose, atol=1e-9)
    p = np.array([[0.1, 0.2, 0.3]])
    np.testing.assert_allclose(transform_points(invert(T), transform_points(T, p)), p, atol=1e-12)


def test_camera_file_round_trip(tmp_path) -> None:
    cam = fixed_camera()
    path = save_camera(tmp_path / "camera.yaml", cam)
    loaded = load_camera(path)
    np.testing.assert_allclose(loaded.camera_matrix, cam.camera_matrix)
    np.testing.assert_allclose(loaded.distortion, cam.distortion)
    np.testing.assert_allclose(loaded.base_from_camera, cam.base_from_camera)
    assert loaded.flange_from_camera is None


@pytest.mark.parametrize(
    ("mutate", "message"),
    [
        (lambda d: d.pop("camera_matrix"), "missing key"),
        (lambda d: d["camera_matrix"]["data"].__setitem__(0, float("nan")), "finite"),
        (lambda d: d.__setitem__("distortion_model", "fisheye"), "plumb_bob"),
        (lambda d: d["base_from_camera"]["data"].__setitem__(0, 3.0), "rigid"),
    ],
)
def test_bad_camera_file_names_the_key(tmp_path, mutate, message) -> None:
    import yaml

    data = camera_to_dict(fixed_camera())
    mutate(data)
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(InputError, match=message) as info:
        load_camera(path)
    assert str(path) in str(info.value)
