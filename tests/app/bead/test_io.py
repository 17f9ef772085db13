"""Point cloud I/O: round trips in every format, unit detection, bad files named exactly."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from app.bead.io import check_units, detect_units, load_cloud, read_points, write_points
from app.errors import InputError


def _patch(n: int = 4000, seed: int = 0) -> np.ndarray:
    """An 80 mm square patch sampled ~1.3 mm apart, in metres, far from the origin."""
    rng = np.random.default_rng(seed)
    uv = rng.uniform(-0.04, 0.04, size=(n, 2))
    return np.column_stack([uv, 0.002 * np.sin(uv[:, 0] * 50)]) + np.array([0.5, -0.2, 0.3])


@pytest.mark.parametrize("suffix", [".ply", ".pcd", ".xyz", ".npy"])
def test_round_trip_keeps_points_and_order(tmp_path: Path, suffix: str) -> None:
    pts = _patch()
    path = write_points(tmp_path / f"c{suffix}", pts)
    back = read_points(path)
    assert back.shape == pts.shape
    tol = 1e-6 if suffix == ".xyz" else 1e-9
    np.testing.assert_allclose(back, pts, atol=tol)


def test_units_detected_for_metres_and_millimetres(tmp_path: Path) -> None:
    pts = _patch()
    assert detect_units(pts) == "m"
    assert detect_units(pts * 1e3) == "mm"
    write_points(tmp_path / "mm.ply", pts * 1e3)
    cloud = load_cloud(tmp_path / "mm.ply")
    assert cloud.units == "mm" and cloud.units_source == "detected"
    np.testing.assert_allclose(cloud.points, pts, atol=1e-9)


def test_declared_units_that_contradict_the_cloud_are_refused(tmp_path: Path) -> None:
    write_points(tmp_path / "mm.ply", _patch() * 1e3)
    with pytest.raises(InputError, match="units"):
        load_cloud(tmp_path / "mm.ply", units="m")
    with pytest.raises(InputError, match="units"):
        check_units(_patch(), "mm")


def test_implausible_scale_is_refused() -> None:
    with pytest.raises(InputError, match="units"):
        detect_units(_patch() * 1e6)  # micrometres


def test_nan_empty_and_missing_files(tmp_path: Path) -> None:
    pts = _patch()
    pts[7] = np.nan
    np.save(tmp_path / "nan.npy", pts)
    with pytest.raises(InputError, match="NaN"):
        load_cloud(tmp_path / "nan.npy")
    (tmp_path / "empty.ply").write_bytes(b"")
    with pytest.raises(InputError, match="empty"):
        load_cloud(tmp_path / "empty.ply")
    np.save(tmp_path / "none.npy", np.zeros((0, 3)))
    with pytest.raises(InputError, match="0 points"):
        load_cloud(tmp_path / "none.npy")
    with pytest.raises(InputError, match="not found"):
        load_cloud(tmp_path / "missing.pcd")
    (tmp_path / "cloud.stl").write_text("solid x")
    with pytest.raises(InputError, match=r"expected a \.ply"):
        load_cloud(tmp_path / "cloud.stl")


def test_nan_in_a_ply_is_reported_not_dropped(tmp_path: Path) -> None:
    pts = _patch()
    pts[3, 1] = np.nan
    write_points(tmp_path / "nan.ply", pts)
    with pytest.raises(InputError, match=r"NaN|header says"):
        load_cloud(tmp_path / "nan.ply")


def test_real_scans_are_millimetres(external: Path) -> None:
    root = external / "weld_bead_pcd_steven_augmentus" / "data"
    scans = sorted(root.rglob("*.pcd"))
    assert len(scans) == 4
    for scan in scans:
        cloud = load_cloud(scan)
        assert cloud.units == "mm", scan.name
        assert 0.05 < float(np.ptp(cloud.points, axis=0).max()) < 0.5
