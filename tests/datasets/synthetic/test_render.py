"""Renderer: projection consistency with CameraModel, mask truth, cleaning, determinism, speed."""

from __future__ import annotations

import time
from dataclasses import replace

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from calibration.camera import CameraModel
from calibration.se3 import invert, transform_points
from datasets.synthetic import render as rd
from datasets.synthetic.cameras import fixed_camera, wrist_camera, wrist_view_pose
from datasets.synthetic.scene import sample_scene


def crop(camera: CameraModel, u0: int, v0: int, w: int, h: int) -> CameraModel:
    """The same lens seen through a window of the sensor: distortion is defined on normalised
    coordinates, so shifting the principal point gives exactly the cropped image."""
    K = camera.camera_matrix.copy()
    K[0, 2] -= u0
    K[1, 2] -= v0
    return replace(camera, width=w, height=h, camera_matrix=K)


def kinds_at(scene, camera: CameraModel, T: np.ndarray, uv: np.ndarray) -> np.ndarray:
    frame_from_camera = scene.frame_from_base @ T
    d = (rd.pixel_rays_exact(camera, uv) @ frame_from_camera[:3, :3].T).astype(np.float32)
    return rd._trace(scene, frame_from_camera[:3, 3], d).kind


@settings(max_examples=25)
@given(st.integers(0, 2**31 - 1))
def test_truth_corner_projects_onto_the_traced_corner(seed: int) -> None:
    """0.3 px inside the projected outer vertex (along the projected diagonal) the rays hit the
    top face or its flash; 0.3 px outside they miss it: the vertex is where the renderer draws
    it to better than half a pixel, distortion included."""
    rng = np.random.default_rng(seed)
    scene = sample_scene(rng, clean=True)
    cam = fixed_camera(rng)
    t = scene.corner_truth(scene.target_corner)
    uv0 = cam.project_base(t.outer_vertex_base)
    inner = cam.project_base(t.outer_vertex_base + np.array([*(0.01 * t.seam_direction_base), 0]))
    u = (inner - uv0) / np.linalg.norm(inner - uv0)
    uv = np.array([uv0 + 0.3 * u, uv0 - 0.3 * u])
    k = kinds_at(scene, cam, cam.base_from_camera, uv)
    assert k[0] in (rd.TOP, rd.FLASH)
    assert k[1] not in (rd.TOP, rd.FLASH)
    # and along each outer edge, 0.3 px either side of the projected edge
    for edge_dir in _edge_directions(scene):
        p_edge = t.outer_vertex_base + np.array([*(0.03 * edge_dir), 0])
        e_uv = cam.project_base(p_edge)
        in_uv = cam.project_base(p_edge + np.array([*(0.01 * t.seam_direction_base), 0]))
        n = (in_uv - e_uv) / np.linalg.norm(in_uv - e_uv)
        k = kinds_at(scene, cam, cam.base_from_camera, np.array([e_uv + 0.3 * n, e_uv - 0.3 * n]))
        assert k[0] == rd.TOP and k[1] != rd.TOP


def _edge_directions(scene) -> list[np.ndarray]:
    """Base-frame unit vectors from the target corner's outer vertex along its two outer edges."""
    c = scene.corners[scene.target_corner]
    d = c.direction_local
    e1 = np.array([d[0], 0.0]) / abs(d[0])
    e2 = np.array([0.0, d[1]]) / abs(d[1])
    R2 = scene.base_from_frame[:2, :2]
    return [R2 @ e1, R2 @ e2]


def test_rendered_corner_edges_fit_the_truth() -> None:
    """Image level: the antialiased grey level of the rendered top face, fitted along both
    outer edges, puts the corner within 0.5 px of camera.project_base(truth)."""
    rng = np.random.default_rng(21)
    scene = sample_scene(rng, clean=True, colour="white", cluttered=False)
    scene.table.colour = (0.1, 0.1, 0.1)
    scene.grooves = []
    scene.edge_bevel = 0.0
    cam0 = fixed_camera()
    t = scene.corner_truth(scene.target_corner)
    uv0 = cam0.project_base(t.outer_vertex_base)
    u0, v0 = int(uv0[0]) - 60, int(uv0[1]) - 60
    cam = crop(cam0, u0, v0, 120, 120)
    out = rd.render(scene, cam, cam.base_from_camera)
    g = out.image.astype(np.float64).mean(axis=2)
    # sub-pixel edge points along each edge from the 50 % crossing of the grey level
    lines = []
    centre = cam.project_base(t.outer_vertex_base)
    assert centre == pytest.approx(uv0 - [u0, v0])
    for edge_dir in _edge_directions(scene):
        a = cam.project_base(t.outer_vertex_base + np.array([*(0.012 * edge_dir), 0]))
        b = cam.project_base(t.outer_vertex_base + np.array([*(0.035 * edge_dir), 0]))
        d = (b - a) / np.linalg.norm(b - a)
        n = np.array([-d[1], d[0]])
        pts = []
        for s in np.linspace(0, np.linalg.norm(b - a), 25):
            p = a + s * d
            prof = np.linspace(-6, 6, 121)
            q = p[None] + prof[:, None] * n[None]
            vals = _bilinear(g, q)
            lo, hi = vals.min(), vals.max()
            mid = (lo + hi) / 2
            k = np.nonzero(np.diff(np.sign(vals - mid)))[0]
            if k.size != 1:
                continue
            k = k[0]
            f = (mid - vals[k]) / (vals[k + 1] - vals[k])
            pts.append(q[k] + f * (q[k + 1] - q[k]))
        pts = np.array(pts)
        assert len(pts) > 15
        c = pts.mean(axis=0)
        _, _, vt = np.linalg.svd(pts - c)
        lines.append((c, vt[0]))
    (c1, d1), (c2, d2) = lines
    A = np.column_stack([d1, -d2])
    s = np.linalg.solve(A, c2 - c1)
    corner = c1 + s[0] * d1
    # the blur widens the edge symmetrically, so the 50 % crossing stays on the true edge
    assert np.linalg.norm(corner - centre) < 0.5


def test_edge_antialiasing_matches_a_dense_reference() -> None:
    """The adaptive 3x3 supersampling of edge pixels against 6x6 supersampling everywhere
    (a 6x larger render, box-averaged): grey levels agree to a few levels at the edges, so an
    edge's sub-pixel position survives in the image."""
    rng = np.random.default_rng(31)
    scene = sample_scene(rng, cluttered=True)
    cam0 = fixed_camera()
    uv0 = cam0.project_base(scene.corner_truth(scene.target_corner).outer_vertex_base)
    u0, v0 = int(uv0[0]) - 40, int(uv0[1]) - 40
    cam = crop(cam0, u0, v0, 80, 80)
    out = rd.render(scene, cam, cam.base_from_camera, blur_sigma=0).image.astype(float)
    f = 6
    K = cam.camera_matrix.copy()
    K[:2, :2] *= f
    K[:2, 2] = K[:2, 2] * f + (f - 1) / 2  # pixel centres of the dense grid
    dense = replace(cam, width=80 * f, height=80 * f, camera_matrix=K)
    ref = rd.render(scene, dense, cam.base_from_camera, blur_sigma=0).image.astype(float)
    ref = ref.reshape(80, f, 80, f, 3).mean(axis=(1, 3))
    diff = np.abs(out - ref).max(axis=2)
    # the gamma curve makes averaging in display space differ slightly from averaging
    # radiance: allow for it, and compare where the scene has edges
    edges = np.abs(np.gradient(ref.mean(axis=2))).sum(axis=0) > 20
    assert edges.sum() > 50
    assert np.median(diff[edges]) < 6 and np.percentile(diff[edges], 90) < 20
    assert np.median(diff[~edges]) < 2


def _bilinear(img: np.ndarray, q: np.ndarray) -> np.ndarray:
    x, y = q[:, 0], q[:, 1]
    x0, y0 = np.floor(x).astype(int), np.floor(y).astype(int)
    fx, fy = x - x0, y - y0
    return (
        img[y0, x0] * (1 - fx) * (1 - fy)
        + img[y0, x0 + 1] * fx * (1 - fy)
        + img[y0 + 1, x0] * (1 - fx) * fy
        + img[y0 + 1, x0 + 1] * fx * fy
    )


@pytest.fixture(scope="module")
def wrist_view():
    rng = np.random.default_rng(7)
    scene = sample_scene(rng, cluttered=True)
    cam = wrist_camera()
    T = wrist_view_pose(scene, 1, camera=cam)
    return scene, cam, T, rd.render(scene, cam, T)


def test_wrist_mask_follows_the_true_centerline(wrist_view) -> None:
    scene, cam, T, out = wrist_view
    mask = out.seam_mask == 2
    assert mask.any() and not np.any(out.seam_mask[~mask])
    line = scene.corner_truth(1).seam_centerline_base
    uv = cam.project(transform_points(invert(T), line))
    inside = (uv[:, 0] > 2) & (uv[:, 0] < cam.width - 3) & (uv[:, 1] > 2) & (uv[:, 1] < 477)
    px = np.round(uv[inside]).astype(int)
    on = mask[px[:, 1], px[:, 0]]
    assert on.mean() > 0.8  # breaks and cleaned gaps excepted
    # every mask pixel is within the strip's half width (plus blobs) of the centerline
    vs, us = np.nonzero(mask)
    d = np.min(
        np.linalg.norm(np.stack([us, vs], -1)[:, None, :] - uv[inside][None, ::4], axis=-1), axis=1
    )
    assert d.max() < 7.0 / 0.2  # 7 mm at the finest 0.2 mm/px
    # depth is the distance along the ray: the camera is ~0.25 m above the top face
    assert np.median(out.depth[mask]) == pytest.approx(0.25, abs=0.01)


def test_cleaning_shows_in_the_next_render(wrist_view) -> None:
    scene, cam, T, out = wrist_view
    t = scene.corner_truth(1)
    d = np.array([*t.seam_direction_base, 0.0])
    path = np.vstack([t.seam_centerline_base[0] - 0.008 * d, t.seam_centerline_base])
    path = path + np.array([0, 0, 0.0002])
    assert scene.remove_flash(path, 0.008) > 0
    after = rd.render(scene, cam, T)
    assert not np.any(after.seam_mask == 2)
    # the corner is still there: the image changed only where the tool passed (the flash is
    # gone, a knife trace as wide as its swath is left)
    changed = np.abs(after.image.astype(int) - out.image.astype(int)).max(axis=2) > 10
    assert changed.any()
    from datasets.synthetic.cameras import mm_per_px_at

    uv = cam.project(transform_points(invert(T), path))
    line = np.full(changed.shape, 255, np.uint8)
    cv2.polylines(line, [np.round(uv).astype(np.int32)], False, 0, 1)
    dist_px = cv2.distanceTransform(line, cv2.DIST_L2, 5)
    reach_px = (0.008 + 0.001) * 1e3 / mm_per_px_at(cam, T, scene.profile_height)
    assert np.mean(dist_px[changed] <= reach_px) > 0.99
    assert changed.mean() < 0.15


def test_render_is_deterministic() -> None:
    def once() -> np.ndarray:
        rng = np.random.default_rng(9)
        scene = sample_scene(rng)
        cam = wrist_camera()
        T = wrist_view_pose(scene, 0, rng, camera=cam)
        return rd.render(scene, cam, T, rng=rng).image

    assert np.array_equal(once(), once())


def test_image_rays_match_camera_model() -> None:
    cam = fixed_camera(np.random.default_rng(4))
    rays = rd.image_rays(cam).reshape(cam.height, cam.width, 3)
    sel = [(0, 0), (1023, 1279), (511, 640), (100, 1200)]
    for v, u in sel:
        uv = cam.project(rays[v, u].astype(np.float64))
        assert np.abs(uv - [u, v]).max() < 2e-3  # float32 storage of the ray


def test_render_timing_smoke() -> None:
    rng = np.random.default_rng(2)
    scene = sample_scene(rng, cluttered=True)
    cam = wrist_camera()
    T = wrist_view_pose(scene, 0, rng, camera=cam)
    rd.render(scene, cam, T)  # warm the ray cache
    t0 = time.perf_counter()
    rd.render(scene, cam, T, rng=rng)
    assert time.perf_counter() - t0 < 3.0  # generous: two shared cores


@settings(max_examples=25)
@given(st.integers(0, 2**31 - 1))
def test_wrist_view_pose_scale_and_aim(seed: int) -> None:
    from datasets.synthetic.cameras import mm_per_px_at

    rng = np.random.default_rng(seed)
    scene = sample_scene(rng, clean=True)
    cam = wrist_camera()
    i = int(rng.integers(0, 4))
    T = wrist_view_pose(scene, i, rng, camera=cam)
    assert 0.2 <= mm_per_px_at(cam, T, scene.profile_height) <= 0.36  # tilt adds up to 0.4 %
    # looking down within 5 degrees
    assert np.degrees(np.arccos(-T[2, 2])) <= 5.0 + 1e-9
    # some of the seam is in view
    line = scene.corner_truth(i).seam_centerline_base
    uv = cam.project(transform_points(invert(T), line))
    inside = (uv[:, 0] >= 0) & (uv[:, 0] < 640) & (uv[:, 1] >= 0) & (uv[:, 1] < 480)
    assert inside.mean() > 0.3


def test_odd_poses_render_without_error() -> None:
    from calibration.se3 import look_at
    from datasets.synthetic.cameras import looking_down

    scene = sample_scene(np.random.default_rng(0))
    cam = wrist_camera()
    side = rd.render(scene, cam, look_at([0.0, -1.0, 0.3], [0.5, 0.0, 0.3]))
    assert np.isinf(side.depth).mean() == pytest.approx(0.5, abs=0.01)  # above the horizon
    assert np.median(side.image[np.isinf(side.depth)]) == 0  # black sky (blur bleeds a bit)
    below = rd.render(scene, cam, looking_down(np.array([0.5, 0.0, -0.5])))
    assert np.all(below.surface == rd.NONE) and not below.seam_mask.any()


def test_box_on_the_table_is_hit_at_its_top() -> None:
    from datasets.synthetic.cameras import looking_down
    from datasets.synthetic.scene import Box

    scene = sample_scene(np.random.default_rng(3), cluttered=False)
    outer = scene.corner_truth(scene.target_corner).outer_vertex_base
    away = outer[:2] - 0.15 * scene.corner_truth(scene.target_corner).seam_direction_base
    scene.table.boxes = [Box(away, 0.3, (0.06, 0.04, 0.05), (0.2, 0.5, 0.8))]
    cam = wrist_camera()
    T = looking_down(np.array([*away, 0.3]), yaw=0.7)
    out = rd.render(scene, cam, T)
    v, u = int(round(cam.cy)), int(round(cam.cx))
    assert out.surface[v, u] == rd.OBJECT
    assert out.depth[v, u] == pytest.approx(0.25, abs=1e-3)
    # the box's footprint: 6 x 4 cm at 0.25 m with f = 900 px is ~ 216 x 144 px of top face
    z = out.depth * rd.image_rays(cam)[:, 2].reshape(480, 640)  # distance along the axis
    top = (out.surface == rd.OBJECT) & (np.abs(z - 0.25) < 1e-4)
    assert top.sum() == pytest.approx(0.06 * 0.04 * (900 / 0.25) ** 2, rel=0.05)


def test_default_wrist_pose_centres_the_seam_and_points_the_tool_down() -> None:
    scene = sample_scene(np.random.default_rng(8), clean=True)
    cam = wrist_camera()
    T = wrist_view_pose(scene, 3, camera=cam)
    t = scene.corner_truth(3)
    mid = (t.outer_vertex_base + t.inner_vertex_base) / 2
    uv = cam.project(transform_points(invert(T), mid))
    assert uv == pytest.approx([cam.cx, cam.cy], abs=1e-6)
    # image x runs along the seam, from the outer vertex to the inner one
    a, b = cam.project(
        transform_points(invert(T), np.stack([t.outer_vertex_base, t.inner_vertex_base]))
    )
    assert b[0] > a[0] and abs(b[1] - a[1]) < 1e-6 * abs(b[0] - a[0]) + 1e-6
    # the flange that carries this camera points its tool axis straight down
    base_from_flange = T @ invert(cam.flange_from_camera)
    assert base_from_flange[:3, 2] == pytest.approx([0, 0, -1])
