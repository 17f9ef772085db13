"""Line tools of the corner locator: direction clustering without the 0/π wrap, robust
fits, intersections, sub-pixel steps and the orientation-restricted Hough transform."""

from __future__ import annotations

import cv2
import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from app.vision.lines import (
    Line2,
    angle_difference,
    cluster_directions,
    doubled_angle_embedding,
    fit_line_robust,
    intersect,
    oriented_hough,
    subpixel_edges_along_normals,
)


def test_doubled_angle_has_no_wrap() -> None:
    e = doubled_angle_embedding(np.deg2rad([0.5, 179.5, 90.0]))
    assert np.linalg.norm(e[0] - e[1]) < 0.04  # 1° apart, not 179°
    assert np.linalg.norm(e[0] - e[2]) > 1.9  # perpendicular lines are opposite


def test_clusters_join_lines_across_zero_and_pi() -> None:
    angles = np.deg2rad([0.3, 179.6, 1.0, 178.8, 90.2, 89.5, 91.0, 45.0, 44.2])
    labels, centres = cluster_directions(angles, np.ones(len(angles)), k=3)
    assert len(set(labels[:4])) == 1  # the near-horizontal lines are one family
    assert len(set(labels[4:7])) == 1
    assert len(set(labels[7:])) == 1
    assert len(set(labels)) == 3
    horizontal = centres[labels[0]]
    assert float(angle_difference(horizontal, 0.0)) < np.deg2rad(1.0)


@given(
    st.floats(0.0, np.pi),
    st.floats(-50.0, 50.0),
    st.floats(-50.0, 50.0),
    st.integers(0, 2**31 - 1),
)
def test_robust_fit_ignores_outliers(angle: float, x0: float, y0: float, seed: int) -> None:
    rng = np.random.default_rng(seed)
    d = np.array([np.cos(angle), np.sin(angle)])
    n = np.array([-d[1], d[0]])
    t = rng.uniform(-100, 100, 200)
    pts = np.array([x0, y0]) + t[:, None] * d + rng.normal(0, 0.2, 200)[:, None] * n
    bad = rng.choice(200, 40, replace=False)
    pts[bad] += rng.uniform(3, 30, 40)[:, None] * n * rng.choice([-1, 1], 40)[:, None]
    line, inliers = fit_line_robust(pts, threshold=1.5)
    assert float(angle_difference(line.angle, angle % np.pi)) < np.deg2rad(0.2)
    assert abs(line.signed_distance(np.array([[x0, y0]]))[0]) < 0.15
    assert not inliers[bad].any()


@given(st.floats(0.0, np.pi), st.floats(0.3, np.pi / 2))
def test_intersection_lies_on_both_lines(a: float, gap: float) -> None:
    p = np.array([3.0, -2.0])
    la = Line2.from_point_direction(p, [np.cos(a), np.sin(a)])
    lb = Line2.from_point_direction(p, [np.cos(a + gap), np.sin(a + gap)])
    q = intersect(la, lb)
    assert q is not None and np.allclose(q, p, atol=1e-9)
    assert intersect(la, la) is None


def test_subpixel_step_position() -> None:
    # a blurred vertical step at x = 20.3: the located edge must be within 0.05 px
    w = 48
    x = np.arange(w, dtype=np.float64)
    row = 50.0 + 100.0 / (1.0 + np.exp(-(x - 20.3) / 0.7))
    img = np.tile(row, (40, 1)).astype(np.float32)
    pts = np.column_stack([np.full(10, 17.0), np.linspace(10, 30, 10)])
    nrm = np.tile([1.0, 0.0], (10, 1))
    edge, strength, _ = subpixel_edges_along_normals(img, pts, nrm, -6.0, 8.0, sign=1.0)
    assert len(edge) == 10 and np.all(strength > 10)
    assert np.allclose(edge[:, 0], 20.3, atol=0.05)
    # the wrong polarity finds nothing strong
    _, s_neg, _ = subpixel_edges_along_normals(img, pts, nrm, -6.0, 8.0, sign=-1.0)
    assert np.all(s_neg < 1.0)


def test_oriented_hough_separates_close_parallel_lines() -> None:
    img = np.zeros((200, 300), np.uint8)
    img[:, 100:] = 120
    img[:, 106:] = 240  # a second step 6 px away, parallel
    img = cv2.GaussianBlur(img, (3, 3), 0)
    f = img.astype(np.float32)
    gx = cv2.Sobel(f, cv2.CV_32F, 1, 0, ksize=3) / 8
    gy = cv2.Sobel(f, cv2.CV_32F, 0, 1, ksize=3) / 8
    edges = cv2.Canny(img, 40, 80)
    lines = oriented_hough(edges, gx, gy, min_votes=100, max_lines=5)
    rhos = sorted(abs(ln.offset) for ln, _ in lines[:2])
    assert len(lines) >= 2
    assert abs(rhos[0] - 99.5) < 1.5 and abs(rhos[1] - 105.5) < 1.5
    for ln, _ in lines[:2]:
        assert float(angle_difference(ln.angle, np.pi / 2)) < np.deg2rad(1.0)
