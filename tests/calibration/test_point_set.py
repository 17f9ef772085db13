"""Point sets: Umeyama against the paper's example, rigid round trips, ICP, weldment clouds."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from app.errors import InputError
from calibration.point_set import (
    base_from_camera_by_points,
    calibrate_point_set,
    load_cloud,
    load_pointset_file,
    register_clouds,
    rigid_fit,
    to_cloud,
    transform_error,
    umeyama,
)
from calibration.se3 import make_transform, rotation_about, rotvec_to_matrix, transform_points


def test_umeyama_paper_example(external: Path) -> None:
    data = json.loads((external / "algorithm_reference_vectors" / "vectors.json").read_text())
    ref = data["umeyama_similarity"]
    fit = umeyama(ref["x"], ref["y"], with_scale=True)
    assert np.allclose(fit.rotation, ref["R"], atol=1e-12)
    assert fit.scale == pytest.approx(ref["c"], abs=1e-12)
    assert np.allclose(fit.translation, ref["t"], atol=1e-12)


rotvecs = st.tuples(*[st.floats(-3.0, 3.0)] * 3)
shifts = st.tuples(*[st.floats(-2.0, 2.0)] * 3)


@given(rotvecs, shifts, st.integers(0, 10_000))
def test_rigid_fit_round_trip(
    rv: tuple[float, float, float], t: tuple[float, float, float], seed: int
) -> None:
    rng = np.random.default_rng(seed)
    source = rng.uniform(-0.5, 0.5, (8, 3))
    truth = make_transform(rotvec_to_matrix(rv), t)
    T, rms = rigid_fit(source, transform_points(truth, source))
    assert rms < 1e-9
    assert np.allclose(T, truth, atol=1e-9)


def test_rigid_fit_never_returns_a_reflection() -> None:
    rng = np.random.default_rng(0)
    source = rng.uniform(-1, 1, (6, 3))
    mirrored = source * np.array([1.0, 1.0, -1.0])
    T, _ = rigid_fit(source, mirrored)
    assert np.linalg.det(T[:3, :3]) == pytest.approx(1.0)


def test_degenerate_pairs_raise() -> None:
    line = np.outer(np.arange(5.0), [1.0, 2.0, 3.0])
    with pytest.raises(InputError, match="collinear"):
        rigid_fit(line, line + 1.0, name="pairs.yaml: point_pairs")
    with pytest.raises(InputError, match="at least 3 point pairs"):
        rigid_fit(np.zeros((2, 3)), np.zeros((2, 3)))
    with pytest.raises(InputError, match="same shape"):
        rigid_fit(np.zeros((4, 3)), np.zeros((5, 3)))


def _box_surface(rng: np.random.Generator, n: int, size: tuple[float, float, float]) -> np.ndarray:
    """Points sampled on an open box (no bottom face) — a part as a depth camera sees it."""
    sx, sy, sz = size
    faces = rng.integers(0, 5, n)
    u, v = rng.uniform(0, 1, n), rng.uniform(0, 1, n)
    pts = np.zeros((n, 3))
    pts[faces == 0] = np.c_[u * sx, v * sy, np.full(n, sz)][faces == 0]
    pts[faces == 1] = np.c_[np.zeros(n), u * sy, v * sz][faces == 1] @ np.eye(3)[[1, 0, 2]]
    pts[faces == 2] = np.c_[np.full(n, sx), u * sy, v * sz][faces == 2]
    pts[faces == 3] = np.c_[u * sx, np.zeros(n), v * sz][faces == 3]
    pts[faces == 4] = np.c_[u * sx, np.full(n, sy), v * sz][faces == 4]
    return pts


def test_icp_refines_a_noisy_pair_estimate() -> None:
    rng = np.random.default_rng(3)
    truth = make_transform(rotvec_to_matrix([0.2, -2.9, 0.4]), [0.5, -0.3, 0.9])
    part_base = _box_surface(rng, 6000, (0.12, 0.08, 0.05)) + np.array([0.4, -0.1, 0.0])
    scan_base = _box_surface(rng, 6000, (0.12, 0.08, 0.05)) + np.array([0.4, -0.1, 0.0])
    camera_cloud = transform_points(np.linalg.inv(truth), scan_base)
    # Six touched corners with 1 mm TCP error, found in the camera's cloud with 1 mm error.
    corners_base = np.array(
        [
            [0.4, -0.1, 0.05],
            [0.52, -0.1, 0.05],
            [0.52, -0.02, 0.05],
            [0.4, -0.02, 0.05],
            [0.4, -0.1, 0.0],
            [0.52, -0.02, 0.0],
        ]
    )
    touched = corners_base + rng.normal(0, 1e-3, corners_base.shape)
    seen = transform_points(np.linalg.inv(truth), corners_base) + rng.normal(0, 1e-3, (6, 3))
    T_pairs, _ = base_from_camera_by_points(touched, seen)
    T, report = base_from_camera_by_points(
        touched, seen, to_cloud(camera_cloud), to_cloud(part_base)
    )
    deg0, m0 = transform_error(T_pairs, truth)
    deg, m = transform_error(T, truth)
    assert report["icp_fitness"] > 0.9
    assert m < m0 and m < 0.7e-3
    assert deg < deg0 + 0.05 and deg < 0.5


def test_weldment_block_recovers_the_known_move(external: Path) -> None:
    folder = external / "icp_weldment_clouds_thillRobot" / "pcd"
    source = load_cloud(str(folder / "rect_block_02_blndr.pcd"))
    target = load_cloud(str(folder / "rect_block_02_dx100_dy50_rz30_blndr.pcd"))
    truth = make_transform(rotation_about([0, 0, 1], np.radians(30.0)), [0.100, 0.050, 0.0])
    result = register_clouds(source, target)
    deg, m = transform_error(result.target_from_source, truth)
    assert m < 1e-3 and deg < 0.1
    assert result.fitness > 0.95


def test_pointset_file_and_errors(tmp_path: Path) -> None:
    rng = np.random.default_rng(1)
    truth = make_transform(rotvec_to_matrix([0.1, 2.0, -0.3]), [0.6, 0.2, 0.8])
    cam = rng.uniform(-0.2, 0.2, (5, 3)) + np.array([0, 0, 0.7])
    base = transform_points(truth, cam)
    pairs = [{"base": b.tolist(), "camera": c.tolist()} for b, c in zip(base, cam, strict=True)]
    (tmp_path / "p.json").write_text(json.dumps({"point_pairs": pairs}))
    T, report = calibrate_point_set(load_pointset_file(str(tmp_path / "p.json")))
    assert np.allclose(T, truth, atol=1e-9)
    assert report["initialisation"] == "point_pairs"

    bad = {
        "missing.yaml": None,
        "list.yaml": "- 1\n- 2\n",
        "pair.yaml": "point_pairs:\n  - {base: [0, 0, 0]}\n",
        "short.yaml": "point_pairs:\n  - {base: [0, 0], camera: [0, 0, 0]}\n",
        "one_cloud.yaml": "camera_cloud: a.pcd\n",
    }
    for name, text in bad.items():
        if text is not None:
            (tmp_path / name).write_text(text)
        with pytest.raises(InputError) as info:
            load_pointset_file(str(tmp_path / name))
        assert name in str(info.value)


def test_candidate_ranking() -> None:
    from calibration.point_set import Registration, _better

    eye = np.eye(4)
    a = Registration(eye, 0.9, 2e-3, "a")
    b = Registration(eye, 0.9, 1e-3, "b")
    c = Registration(eye, 0.95, 5e-3, "c")
    assert _better(b, a) and not _better(a, b)  # tie on fitness: lower RMSE wins
    assert _better(c, b) and not _better(b, c)  # higher fitness wins
