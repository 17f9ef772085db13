"""The four real weld-bead scans (../shared/external): each gives a path along its bead."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from app.bead.io import load_cloud
from app.bead.plan import trace_bead
from models.bead.infer import segment_points

WEIGHTS = Path(__file__).resolve().parents[3] / "models" / "weights" / "bead.pt"
SCANS = {  # file -> shortest plausible bead path (m): flat plates ~100 mm, the tube's foot, corner
    "flat/seam_2_seg_1.pcd": 0.07,
    "flat/seam_2_seg_2.pcd": 0.07,
    "cylinder/seam_2_seg_6.pcd": 0.05,
    "corner/seam_1_seg_1.pcd": 0.15,
}


@pytest.mark.parametrize(
    "name",
    [
        "flat/seam_2_seg_1.pcd",
        pytest.param("flat/seam_2_seg_2.pcd", marks=pytest.mark.slow),
        pytest.param("cylinder/seam_2_seg_6.pcd", marks=pytest.mark.slow),
        pytest.param("corner/seam_1_seg_1.pcd", marks=pytest.mark.slow),
    ],
)
def test_real_scan_gives_a_path_along_its_bead(external: Path, name: str) -> None:
    """The shipped segmenter (PointNet, geometric fallback) as `bead plan` runs it."""
    cloud = load_cloud(external / "weld_bead_pcd_steven_augmentus" / "data" / name)
    labels, pf, _ = segment_points(cloud.points, weights=str(WEIGHTS), method="pointnet")
    plan = trace_bead(pf.geometry, labels)
    assert plan.length_m > SCANS[name]
    # the path runs over bead points: most stations have bead points within 1.5 mm
    from scipy.spatial import cKDTree

    bead = cloud.points[labels == 1]
    d, _ = cKDTree(bead).query(plan.centerline_m + plan.normals * plan.height_m[:, None])
    assert np.median(d) < 1.5e-3
    assert np.all((plan.height_m >= 0) & (plan.height_m < 8e-3))
