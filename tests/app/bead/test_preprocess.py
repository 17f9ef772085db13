"""Preprocessing: voxel filter, outlier removal, DBSCAN, normals, Poisson resampling."""

from __future__ import annotations

import numpy as np

from app.bead.preprocess import (
    estimate_normals,
    keep_largest_cluster,
    poisson_resample,
    remove_statistical_outliers,
    voxel_filter,
    voxel_grid_filter,
)


def _plane(n: int = 3000, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    uv = rng.uniform(-0.02, 0.02, size=(n, 2))
    return np.column_stack([uv, rng.normal(0, 2e-5, n)])


def test_voxel_filters_average_within_voxels() -> None:
    pts = _plane()
    means, inverse = voxel_grid_filter(pts, 2e-3)
    assert len(means) < len(pts) and inverse.shape == (len(pts),)
    for k in (0, 5, 17):
        np.testing.assert_allclose(means[k], pts[inverse == k].mean(0), atol=1e-12)
    down, rep = voxel_filter(pts, 2e-3)
    assert abs(len(down) - len(means)) <= 0.02 * len(means)
    assert rep.max() < len(pts)


def test_outliers_and_specks_are_removed() -> None:
    pts = _plane()
    stray = np.array([[0.0, 0.0, 0.01], [0.01, 0.01, -0.01]])
    speck = np.array([[0.05, 0.05, 0.0]]) + np.random.default_rng(1).normal(0, 1e-4, (5, 3))
    cloud = np.vstack([pts, stray, speck])
    kept = remove_statistical_outliers(cloud, neighbours=16, std_ratio=2.0)
    assert len(pts) not in kept and len(pts) + 1 not in kept
    assert np.isin(np.arange(len(pts)), kept).mean() > 0.95
    part = keep_largest_cluster(cloud, eps=2e-3, min_points=5)
    assert set(part.tolist()) >= set(range(len(pts) - 20)) and len(pts) + 2 not in part


def test_normals_point_towards_the_viewer() -> None:
    pts = _plane()
    n = estimate_normals(pts, radius=3e-3, towards=np.array([0.0, 0.0, 1.0]))
    assert np.all(n[:, 2] > 0.99)


def test_poisson_resampling_covers_the_patch_evenly() -> None:
    pts = _plane(4000)
    nrm = np.tile([0.0, 0.0, 1.0], (len(pts), 1))
    res = poisson_resample(pts, nrm, spacing=1e-3, depth=6)
    assert len(res.points) > 500
    # the resampled surface stays on the plane and within the data's extent
    assert np.abs(res.points[:, 2]).max() < 1e-3
    assert np.all(np.abs(res.points[:, :2]) <= 0.0201)
