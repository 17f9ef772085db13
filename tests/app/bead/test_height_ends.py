"""Cross-sections cut by a hole, and the bead's rounded ends, are kept out of the height."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from app.bead.height import CAP_BACK, _partial_sections, cap_trim

STEP = 0.5e-3


def test_partial_cross_sections_are_dropped() -> None:
    support = np.full(40, 100)
    half = np.full(40, 5e-3)
    support[20], half[20] = 25, 1.8e-3  # the rim of a hole
    half[25] = np.nan
    out = _partial_sections(support, half)
    assert out[20] and out.sum() == 1


def _capped(r: float, body: int, cap: int) -> tuple[np.ndarray, np.ndarray]:
    """Half-widths of a bead of radius r: ``cap`` stations of a round end on each side."""
    s = (np.arange(cap, 0, -1)) * STEP  # distance past the centerline's end
    chord = np.sqrt(np.clip(r**2 - s**2, 0, None))
    half = np.concatenate([chord, np.full(body, r), chord[::-1]])
    return half, np.full(len(half), 100)


@settings(max_examples=30, deadline=None)
@given(r_mm=st.floats(2.5, 7.0), body=st.integers(30, 120))
def test_round_caps_are_cut_back_to_the_centerline_end(r_mm: float, body: int) -> None:
    r = r_mm * 1e-3
    cap = int(0.9 * r / STEP)
    half, support = _capped(r, body, cap)
    first, last = cap_trim(half, support, STEP)
    # Never past the true ends (stations cap .. cap+body-1); at most ~CAP_BACK r + 1 inside.
    assert cap <= first <= cap + int(np.ceil(CAP_BACK * r / STEP)) + 1
    assert cap + body - 1 - int(np.ceil(CAP_BACK * r / STEP)) - 1 <= last <= cap + body - 1


def test_a_bead_running_off_the_cloud_at_full_width_is_not_cut() -> None:
    half = np.full(60, 5e-3)
    assert cap_trim(half, np.full(60, 100), STEP) == (0, 59)


def test_a_long_taper_is_kept() -> None:
    r = 5e-3
    taper = np.linspace(1e-3, r, 60)  # 30 mm of a narrowing real bead end
    half = np.concatenate([taper, np.full(100, r)])
    first, last = cap_trim(half, np.full(len(half), 100), STEP)
    assert (first, last) == (0, len(half) - 1)


def test_an_end_on_the_part_is_a_cap_one_at_the_cloud_edge_is_not() -> None:
    from types import SimpleNamespace

    from app.bead.height import Profile
    from app.bead.plan import _part_beyond_ends
    from app.bead.surface import Raster

    raster = Raster(lo=np.array([0.0, 0.0]), px=0.5e-3, shape=(200, 100))  # 100 x 50 mm
    counts = np.ones(raster.shape)
    counts[180:] = 0  # the cloud ends at u = 90 mm
    geom = SimpleNamespace(raster=raster, counts=counts)
    path = np.column_stack([np.linspace(20e-3, 88e-3, 137), np.full(137, 25e-3)])
    k = len(path)
    prof = Profile(
        offset=np.zeros(k),
        height=np.ones(k),
        half_width=np.full(k, 5e-3),
        support=np.full(k, 100, dtype=np.int64),
    )
    assert _part_beyond_ends(geom, path, prof) == (True, False)  # type: ignore[arg-type]
