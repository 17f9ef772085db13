"""The thesis' literal locator (the benchmark baseline) on an ideal drawing of its model:
two frame edges and a seam through one point, nothing else in the image."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from app.errors import NothingFoundError
from app.vision.corner_literal import locate_corner_literal
from calibration.camera import CameraModel
from calibration.se3 import look_at


def _camera() -> CameraModel:
    K = np.array([[1450.0, 0.0, 639.5], [0.0, 1450.0, 511.5], [0.0, 0.0, 1.0]])
    T = look_at([0.45, 0.0, 1.0], [0.45, 0.0, 0.0], up=(0.0, 1.0, 0.0))
    return CameraModel(1280, 1024, K, np.zeros(5), base_from_camera=T)


def test_literal_finds_the_common_point_of_three_lines() -> None:
    cam = _camera()
    img = np.full((1024, 1280, 3), 40, np.uint8)
    p = (700, 450)
    for angle in (10.0, 55.0, 100.0):  # two edges 90° apart and the bisecting seam
        d = np.array([np.cos(np.deg2rad(angle)), np.sin(np.deg2rad(angle))])
        a = (int(p[0] + 600 * d[0]), int(p[1] + 600 * d[1]))
        cv2.line(img, p, a, (230, 230, 230), 3, cv2.LINE_AA)
    res = locate_corner_literal(img, cam, 0.08)
    assert np.linalg.norm(res.corner_px - np.array(p)) < 3.0
    assert res.corner_base_m[2] == pytest.approx(0.08)


def test_literal_reports_nothing_on_a_blank_image() -> None:
    with pytest.raises(NothingFoundError):
        locate_corner_literal(np.full((1024, 1280, 3), 90, np.uint8), _camera(), 0.08)
