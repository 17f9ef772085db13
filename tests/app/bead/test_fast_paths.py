"""The torch- and Open3D-free paths of the bead command agree with the libraries they replace."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from app.bead.geometry import ransac_plane
from app.bead.io import _read_ply_fast, read_points, write_points
from app.bead.preprocess import keep_largest_cluster, largest_cluster

WEIGHTS = Path("models/weights/bead.pt")


def test_fast_ply_reader_matches_open3d(tmp_path: Path) -> None:
    import open3d as o3d

    pts = np.random.default_rng(1).normal(size=(500, 3)) * 0.05 + [0.3, -0.2, 0.5]
    path = write_points(tmp_path / "c.ply", pts)
    fast = _read_ply_fast(path)
    assert fast is not None
    ref = np.asarray(o3d.io.read_point_cloud(str(path)).points)
    np.testing.assert_array_equal(fast, ref)
    np.testing.assert_array_equal(read_points(path), pts)


def test_fast_ply_reader_extra_float_fields_and_fallbacks(tmp_path: Path) -> None:
    pts = np.random.default_rng(2).normal(size=(40, 3)).astype(np.float32)
    rec = np.zeros(40, dtype=[("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("red", "u1")])
    rec["x"], rec["y"], rec["z"] = pts.T
    head = (
        "ply\nformat binary_little_endian 1.0\nelement vertex 40\nproperty float x\n"
        "property float y\nproperty float z\nproperty uchar red\nend_header\n"
    )
    p = tmp_path / "extra.ply"
    p.write_bytes(head.encode() + rec.tobytes())
    np.testing.assert_array_equal(_read_ply_fast(p), pts.astype(np.float64))
    ascii_ply = tmp_path / "a.ply"
    write_points(ascii_ply, pts.astype(np.float64), binary=False)
    assert _read_ply_fast(ascii_ply) is None  # left to Open3D
    np.testing.assert_allclose(read_points(ascii_ply), pts, rtol=1e-5, atol=1e-6)


def test_scipy_dbscan_matches_open3d() -> None:
    rng = np.random.default_rng(3)
    blob = rng.uniform(0, 0.05, size=(800, 3)) * [1, 1, 0.02]
    speck = rng.uniform(0, 0.002, size=(20, 3)) + 0.2
    lone = rng.uniform(-1, -0.5, size=(5, 3))
    pts = np.concatenate([blob, speck, lone])
    ours = largest_cluster(pts, eps=6e-3, min_points=3)
    ref = keep_largest_cluster(pts, eps=6e-3, min_points=3)
    np.testing.assert_array_equal(np.sort(ours), np.sort(ref))


def test_ransac_plane_finds_the_dominant_plane() -> None:
    rng = np.random.default_rng(4)
    plane = np.column_stack([rng.uniform(-0.05, 0.05, (2000, 2)), rng.normal(0, 1e-4, 2000)])
    tube = rng.uniform(-0.01, 0.01, (800, 3)) + np.array([0, 0, 0.03])
    _, _, c, d = ransac_plane(np.concatenate([plane, tube]), 0.5e-3, 150)
    assert abs(abs(c) - 1) < 1e-3 and abs(d) < 2e-4


@pytest.mark.skipif(not WEIGHTS.is_file(), reason="shipped bead weights absent")
def test_numpy_pointnet_matches_torch() -> None:
    import torch

    from app.bead.pointnet_numpy import NumpyBeadPointNet, predict_labels
    from models.bead.build import load_weights
    from models.bead.infer import predict_features

    torch.set_num_threads(1)
    ref = load_weights(str(WEIGHTS))
    ours = NumpyBeadPointNet.load(WEIGHTS)
    x = np.random.default_rng(5).normal(size=(2, 12, 512)).astype(np.float32)
    with torch.inference_mode():
        want = ref(torch.from_numpy(x)).numpy()
    np.testing.assert_allclose(ours(x), want, atol=1e-4)
    feats = np.random.default_rng(6).normal(size=(5000, 12)).astype(np.float32)
    assert (predict_labels(feats, ours) == predict_features(feats, ref)).mean() > 0.999


def test_foreign_weights_are_refused(tmp_path: Path) -> None:
    from app.bead.pointnet_numpy import read_torch_state
    from app.errors import InputError

    bad = tmp_path / "w.pt"
    bad.write_bytes(b"not a zip")
    with pytest.raises(InputError, match="could not load"):
        read_torch_state(bad)
