"""The fixed-camera corner locator: a golden output on a shipped image, and accuracy on
scenes from the team renderer.

Rendering costs a few seconds per image, so the module renders four scenes once: three from
the fixed-camera data set generator (seed 515) and one whose frame edges run exactly along the
base axes (top-view directions at 0 and π/2: the wrap of undirected angles).
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest

from app.errors import InputError, NothingFoundError
from app.vision.corner_locator import CornerResult, draw_corner, locate_corner
from calibration.camera import CameraModel
from calibration.camera_io import load_camera

SEED = 515


def _axis_aligned() -> tuple[np.ndarray, CameraModel, dict[str, Any]]:
    from datasets.synthetic.cameras import fixed_camera
    from datasets.synthetic.render import render
    from datasets.synthetic.scene import sample_scene

    rng = np.random.default_rng([SEED, 99])
    scene = sample_scene(rng, cluttered=False, orientation_jitter=0.0, colour="white")
    camera = fixed_camera(None)  # no yaw: base x is image u
    image = render(scene, camera, camera.base_from_camera, rng=rng).image
    truth = scene.corner_truth(scene.target_corner)
    rec = {
        "corner_base_m": truth.outer_vertex_base.tolist(),
        "seam_direction_base": truth.seam_direction_base.tolist(),
        "plane_z": scene.profile_height,
    }
    return image, camera, rec


@pytest.fixture(scope="module")
def scenes() -> dict[str, tuple[np.ndarray, CameraModel, dict[str, Any]]]:
    from datasets.synthetic.fixed_set import fixed_sample

    out = {}
    for name, index, table in (
        ("plain0", 0, "plain"),
        ("plain1", 1, "plain"),
        ("clut0", 0, "cluttered"),
    ):
        _, camera, rendered, rec = fixed_sample(SEED, index, table=table)
        out[name] = (rendered.image, camera, rec)
    out["axis"] = _axis_aligned()
    return out


def _error_mm(res: CornerResult, rec: dict[str, Any]) -> float:
    return float(np.linalg.norm(res.corner_base_m[:2] - np.asarray(rec["corner_base_m"][:2])) * 1e3)


GOLDEN = Path(__file__).parent / "data_corner_golden"


def test_golden_fixed_image() -> None:
    """A shipped rendering (JPEG, so it stays fixed while the renderer evolves): the locator's
    output is pinned; re-pin only for an intended change of the locator."""
    image = cv2.imread(str(GOLDEN / "image.jpg"), cv2.IMREAD_COLOR)
    camera = load_camera(GOLDEN / "camera.yaml")
    rec = json.loads((GOLDEN / "truth.json").read_text())
    res = locate_corner(image, camera, rec["plane_z"])
    assert np.allclose(res.corner_px, [697.7724, 430.4710], atol=0.02)
    assert np.allclose(res.corner_base_m[:2], [0.5029375, 0.0279077], atol=2e-5)
    assert np.allclose(res.seam_direction_base, [-0.599759, 0.800181], atol=1e-4)
    assert res.corner_base_m[2] == pytest.approx(rec["plane_z"], abs=1e-9)
    assert _error_mm(res, rec) < 0.3
    assert 0.9 <= res.confidence <= 1.0
    assert set(res.to_json()) >= {"corner_px", "corner_base_m", "seam_direction_base", "confidence"}


@pytest.mark.parametrize("name", ["plain1", "clut0", "axis"])
def test_accuracy_on_seeded_scenes(scenes, name: str) -> None:
    image, camera, rec = scenes[name]
    res = locate_corner(image, camera, rec["plane_z"])
    assert _error_mm(res, rec) < 1.0
    assert abs(np.linalg.norm(res.seam_direction_base) - 1.0) < 1e-9
    assert np.dot(res.seam_direction_base, rec["seam_direction_base"]) > np.cos(np.deg2rad(1.0))
    # corner_px is in the original (distorted) image and back-projects to corner_base_m
    assert np.allclose(camera.project_base(res.corner_base_m), res.corner_px, atol=1e-6)


def test_edges_along_the_axes_wrap(scenes) -> None:
    """Edges at θ ≈ 0 and π in the top view: the same family, the corner still found."""
    image, camera, rec = scenes["axis"]
    seam = np.asarray(rec["seam_direction_base"])
    assert min(abs(seam[0]), abs(seam[1])) == pytest.approx(np.sqrt(0.5), abs=1e-9)
    res = locate_corner(image, camera, rec["plane_z"])
    assert _error_mm(res, rec) < 1.0


def test_wrong_plane_height_moves_the_corner_not_the_pixel(scenes) -> None:
    image, camera, rec = scenes["plain1"]
    a = locate_corner(image, camera, rec["plane_z"])
    b = locate_corner(image, camera, rec["plane_z"] - 0.004)
    assert b.corner_base_m[2] == pytest.approx(rec["plane_z"] - 0.004)
    assert np.linalg.norm(a.corner_px - b.corner_px) < 2.0


def test_nothing_found_on_an_empty_table(scenes) -> None:
    image, camera, rec = scenes["plain0"]
    blank = np.full_like(image, 128)
    rng = np.random.default_rng(1)
    blank = np.clip(blank + rng.normal(0, 2, blank.shape), 0, 255).astype(np.uint8)
    with pytest.raises(NothingFoundError):
        locate_corner(blank, camera, rec["plane_z"])


def test_bad_inputs_raise_input_error(scenes) -> None:
    image, camera, rec = scenes["plain0"]
    with pytest.raises(InputError, match="expected 1280x1024"):
        locate_corner(image[:-2], camera, rec["plane_z"])
    with pytest.raises(InputError, match="non-empty"):
        locate_corner(np.zeros((0, 0, 3), np.uint8), camera, rec["plane_z"])
    with pytest.raises(InputError, match="cannot reach"):
        locate_corner(image, camera, 5.0)  # above the camera
    with pytest.raises(InputError, match="base_from_camera"):
        locate_corner(image, camera.with_pose(), rec["plane_z"])


def test_draw_corner_marks_the_corner(scenes) -> None:
    image, camera, rec = scenes["plain0"]
    res = locate_corner(image, camera, rec["plane_z"])
    out = draw_corner(image, res)
    assert out.shape == image.shape and out is not image
    assert np.count_nonzero(np.any(out != image, axis=2)) > 500


def test_timing_smoke(scenes) -> None:
    """Well under a second on the shared 2-core test machine (the benchmark measures the
    150 ms budget on one core)."""
    image, camera, rec = scenes["clut0"]
    locate_corner(image, camera, rec["plane_z"])  # top-view map cached for this camera
    t0 = time.process_time()
    locate_corner(image, camera, rec["plane_z"])
    assert time.process_time() - t0 < 1.0
