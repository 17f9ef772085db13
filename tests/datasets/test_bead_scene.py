"""Synthetic bead clouds: the truth agrees with the cloud; the set writer's files."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import cKDTree

from datasets.synthetic.bead_scene import SURFACES, make_bead_scene
from datasets.synthetic.bead_set import write_bead_set


@pytest.mark.parametrize("surface", SURFACES)
def test_truth_is_consistent(surface: str) -> None:
    s = make_bead_scene(7, surface=surface)
    assert s.points.shape[0] == s.labels.shape[0] > 10000
    assert 0.02 < s.labels.mean() < 0.35
    assert np.all((s.height >= 0.4e-3) & (s.height <= 3.2e-3))
    assert np.all((s.width >= 4.5e-3) & (s.width <= 14.5e-3))
    # bead points lie within half a width (plus the bead's own height) of the centerline
    d, j = cKDTree(s.centerline).query(s.points[s.labels == 1])
    assert np.all(d <= s.width[j] / 2 + s.height[j] + 1e-3)
    # centerline steps are even, about 0.5 mm
    step = np.linalg.norm(np.diff(s.centerline, axis=0), axis=1)
    assert 0.3e-3 < np.median(step) < 0.7e-3
    # the cloud is in metres and in front of the robot
    assert 0.05 < float(np.ptp(s.points, axis=0).max()) < 0.25


def test_same_seed_same_scene() -> None:
    a, b = make_bead_scene(3), make_bead_scene(3)
    np.testing.assert_array_equal(a.points, b.points)
    np.testing.assert_array_equal(a.labels, b.labels)


def test_write_bead_set(tmp_path: Path) -> None:
    from app.bead.io import load_cloud

    write_bead_set(tmp_path, n=2, seed=1)
    truth = json.loads((tmp_path / "truth.json").read_text())
    assert truth["units"] == "m" and len(truth["clouds"]) == 2
    for c in truth["clouds"]:
        cloud = load_cloud(tmp_path / c["file"])
        labels = np.load(tmp_path / c["labels"])
        assert cloud.units == "m" and labels.dtype == np.uint8 and len(labels) == len(cloud)
        assert len(c["centerline_m"]) == len(c["height_m"]) == len(c["width_m"])
