"""Scene model: geometry truth, cleaning, sampling ranges."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from datasets.synthetic.scene import (
    STATION_TARGET_XY,
    TARGET_SQUARE_M,
    _erase_path,
    make_flash,
    sample_scene,
)


@pytest.fixture(scope="module")
def scene():
    return sample_scene(np.random.default_rng(3), cluttered=False)


def test_truth_geometry(scene) -> None:
    for i in range(4):
        t = scene.corner_truth(i)
        assert t.outer_vertex_base[2] == pytest.approx(scene.profile_height)
        step = t.inner_vertex_base[:2] - t.outer_vertex_base[:2]
        # the miter of a rectangular frame: profile width along both edges, 45 degrees
        assert np.linalg.norm(step) == pytest.approx(scene.profile_width * np.sqrt(2))
        assert np.linalg.norm(t.seam_direction_base) == pytest.approx(1.0)
        assert step / np.linalg.norm(step) == pytest.approx(t.seam_direction_base)
        line = t.seam_centerline_base
        assert line[0] == pytest.approx(t.outer_vertex_base, abs=1e-9)
        # the centerline wanders by at most a millimetre or so off the miter
        rel = line[:, :2] - t.outer_vertex_base[:2]
        off = rel @ np.array([-t.seam_direction_base[1], t.seam_direction_base[0]])
        assert np.abs(off).max() < 0.003
        assert t.flash_present and t.flash_area_m2 > 1e-5


def test_base_from_frame_is_rotation_about_z(scene) -> None:
    T = scene.base_from_frame
    assert T[2, 3] == 0.0
    assert T[:3, 2] == pytest.approx([0, 0, 1])
    assert T[:3, :3] @ T[:3, :3].T == pytest.approx(np.eye(3))


@given(st.integers(0, 10_000))
def test_sampling_ranges(seed: int) -> None:
    s = sample_scene(np.random.default_rng(seed), clean=True)
    assert 0.06 <= s.profile_width <= 0.12
    assert 0.079 <= s.profile_height <= 0.0866
    t = s.corner_truth(s.target_corner)
    # the target corner lies in the square under the fixed camera
    assert np.all(np.abs(t.outer_vertex_base[:2] - STATION_TARGET_XY) <= TARGET_SQUARE_M / 2)
    # and its diagonal points at 45 + k 90 degrees, +-25
    ang = np.degrees(np.arctan2(t.seam_direction_base[1], t.seam_direction_base[0]))
    dev = (ang - 45 + 45) % 90 - 45
    assert abs(dev) <= 25 + 1e-9
    assert not t.flash_present and s.flash_area_m2(s.target_corner) == 0


def test_remove_flash_partial_then_full() -> None:
    scene = sample_scene(np.random.default_rng(11), cluttered=False)
    i = 2
    t = scene.corner_truth(i)
    before = scene.flash_area_m2(i)
    # a short pass over the first third of the seam removes part of it
    line = t.seam_centerline_base
    removed = scene.remove_flash(line[: len(line) // 3], 0.004)
    assert 0 < removed < before
    assert scene.flash_area_m2(i) == pytest.approx(before - removed)
    # a tool held 5 mm above the top face passes over the flash
    assert scene.remove_flash(line + np.array([0, 0, 0.005]), 0.004) == 0.0
    # a full pass along the centerline, extended past both ends, takes all of it
    d = np.array([*t.seam_direction_base, 0.0])
    path = np.vstack([line[0] - 0.008 * d, line, line[-1] + 0.006 * d])
    scene.remove_flash(path, 0.008)  # wider than the widest blob or squeeze-out
    assert scene.flash_area_m2(i) == 0.0
    # other corners untouched
    assert all(scene.flash_area_m2(k) > 0 for k in range(4) if k != i)


def test_determinism_by_seed() -> None:
    a = sample_scene(np.random.default_rng(5))
    b = sample_scene(np.random.default_rng(5))
    assert a.profile_width == b.profile_width and a.colour == b.colour
    assert np.array_equal(a.corners[0].flash.height, b.corners[0].flash.height)


def test_unknown_range_is_rejected() -> None:
    with pytest.raises(TypeError, match="profile_widht"):
        sample_scene(np.random.default_rng(0), profile_widht=(0.07, 0.08))


def test_golden_scene_seed_0() -> None:
    """Pins the sampler: a change here changes every data set made from these seeds (update the
    numbers deliberately, and say so, when the scene model changes)."""
    s = sample_scene(np.random.default_rng(0))
    t = s.corner_truth(s.target_corner)
    assert (s.colour, s.target_corner, s.table.style) == ("anthracite", 2, "cluttered")
    assert s.profile_width == pytest.approx(0.06245841143617168, abs=1e-12)
    assert s.profile_height == pytest.approx(0.07912561003001682, abs=1e-12)
    assert t.outer_vertex_base == pytest.approx(
        [0.5544173817090645, 0.07580485298916773, 0.07912561003001682], abs=1e-12
    )
    assert t.seam_direction_base == pytest.approx([0.7335074735095, -0.6796813858755515])
    assert s.flash_area_m2(0) == pytest.approx(0.00026984, rel=1e-6)


@settings(max_examples=40)
@given(
    st.floats(-0.004, 0.03),
    st.floats(-0.004, 0.004),
    st.floats(-0.004, 0.03),
    st.floats(-0.004, 0.004),
    st.floats(0.0005, 0.005),
)
def test_erase_path_matches_the_swept_disc(s0: float, n0: float, s1: float, n1: float, r: float):
    """Cells erased by the drawn line agree with an exact point-to-segment distance test
    except within a cell of the swept disc's boundary."""
    f = make_flash(np.random.default_rng(1), 0.03)
    _erase_path(f, np.array([[s0, n0], [s1, n1]]), np.array([True, True]), r)
    rows, cols = f.height.shape
    S = f.s0 + np.arange(rows)[:, None] * f.cell
    N = f.n0 + np.arange(cols)[None, :] * f.cell
    a, b = np.array([s0, n0]), np.array([s1, n1])
    d = b - a
    L2 = max(float(d @ d), 1e-18)
    t = np.clip(((S - a[0]) * d[0] + (N - a[1]) * d[1]) / L2, 0, 1)
    dist = np.hypot(S - a[0] - t * d[0], N - a[1] - t * d[1])
    assert np.all(f.removed[dist < r - 1.5 * f.cell])
    assert not np.any(f.removed[dist > r + 1.5 * f.cell])
