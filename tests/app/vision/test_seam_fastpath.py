"""The vectorised normal-profile centerline (seam_fastpath) on strips with exact centerlines."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import app.vision.seam_fastpath as fpm
from app.vision.seam_contour import Component, binarize, components
from app.vision.seam_fastpath import fast_strip_centerline
from app.vision.seam_path import PathOptions, centerline_from_mask
from app.vision.seam_synth import arc_seam, centerline_errors, random_seam, straight_seam

SIZE = (640, 480)


def _main(mask: np.ndarray) -> Component:
    return max(components(binarize(mask)), key=lambda c: c.blob.area_px)


def _fast(mask: np.ndarray) -> np.ndarray:
    res = fast_strip_centerline(_main(mask), SIZE)
    assert res is not None, "the profile method handed back a plain strip"
    return res[0]


def _assert_close(line: np.ndarray, truth: np.ndarray) -> None:
    """On average within 0.4 px of the truth and nowhere more than 0.55 px over its middle
    80 %; over the middle 90 % (the issue's score, which reaches into the tapered tips)
    within 0.65 px. A binary mask cannot hold better than that everywhere: a strip along the
    pixel rows rounds both edges the same way, so 7 px at v + 0.375 renders as the rows of
    v + 0.75 (hypothesis found that one: 0.375 px everywhere)."""
    inner = centerline_errors(line, truth, middle=0.8)
    assert inner["max"] < 0.55 and inner["mean"] < 0.4, inner
    outer = centerline_errors(line, truth)
    assert outer["max"] < 0.65, outer


@settings(max_examples=12, deadline=None, derandomize=True)
@given(
    st.floats(0.0, 2 * np.pi),
    st.floats(150.0, 380.0),
    st.floats(7.0, 20.0),
    st.floats(-0.5, 0.5),
    st.floats(-0.5, 0.5),
)
def test_straight_strip_any_angle_within_0_4_px(
    angle: float, length: float, width: float, du: float, dv: float
) -> None:
    c = np.array([320.0 + du, 240.0 + dv])
    d = 0.5 * length * np.array([np.cos(angle), np.sin(angle)])
    s = straight_seam(tuple(c - d), tuple(c + d), width)
    line = _fast(s.mask)
    _assert_close(line, s.centerline_px)


@settings(max_examples=10, deadline=None, derandomize=True)
@given(st.floats(0.0, 2 * np.pi), st.floats(250.0, 600.0), st.floats(7.0, 20.0))
def test_gently_curved_strip_within_0_4_px(start: float, radius: float, width: float) -> None:
    """An arc of 200 px on a radius of 250-600 px (the seams' bow), any direction."""
    centre = np.array([320.0, 240.0]) - radius * np.array(
        [np.cos(start + 0.5 * 200 / radius), np.sin(start + 0.5 * 200 / radius)]
    )
    s = arc_seam(tuple(centre), radius, (start, start + 200.0 / radius), width)
    _assert_close(_fast(s.mask), s.centerline_px)


@pytest.mark.parametrize("side", [1.0, -1.0])
@pytest.mark.parametrize("radius", [4, 7])
def test_one_sided_blob_does_not_pull_the_centre(side: float, radius: int) -> None:
    """A lump stuck to one side (up to 7 px proud of a 12 px strip) moves the centre < 1 px."""
    s = straight_seam((100.0, 150.0), (520.0, 300.0), 12.0)
    mask = s.mask.copy()
    t = np.array([420.0, 150.0]) / np.hypot(420.0, 150.0)
    n = np.array([-t[1], t[0]])
    at = np.array([310.0, 225.0]) + side * n * (6.0 + radius - 2)
    cv2.circle(mask, (int(round(at[0])), int(round(at[1]))), radius, 255, -1)
    err = centerline_errors(_fast(mask), s.centerline_px)
    assert err["max"] < 1.0, err


def test_symmetric_widening_keeps_the_middle() -> None:
    """Both sides widen alike (a fin): the centre stays on the middle."""
    s = straight_seam((100.0, 240.0), (540.0, 240.0), 10.0)
    mask = s.mask.copy()
    mask[232:249, 300:330] = 255  # 16 px wide over 30 px, centred on v = 240
    err = centerline_errors(_fast(mask), s.centerline_px)
    assert err["max"] < 0.5, err


def _fan_mask(
    p0: tuple[float, float],
    p1: tuple[float, float],
    width: float,
    fan_px: float,
    grow_left: float,
    grow_right: float,
) -> tuple[np.ndarray, np.ndarray]:
    """A straight strip whose last ``fan_px`` widen into a fan (melt squeezed out at the
    frame's outer corner), each side by ``grow_*`` px at the end (left: the side of the
    direction turned +90 degrees), on top of the strip: its centre stays the strip's."""
    s = straight_seam(p0, p1, width)
    a, b = np.asarray(p0), np.asarray(p1)
    t = (b - a) / np.linalg.norm(b - a)
    n = np.array([-t[1], t[0]])
    st = b - fan_px * t
    fan = np.array(
        [
            st + n * (0.5 * width - 0.5),
            b + n * (0.5 * width + grow_left),
            b - n * (0.5 * width + grow_right),
            st - n * (0.5 * width - 0.5),
        ]
    )
    mask = s.mask.copy()
    cv2.fillPoly(mask, [np.round(fan * 16).astype(np.int32)], 255, cv2.LINE_AA, shift=4)
    return np.where(mask > 127, 255, 0).astype(np.uint8), s.centerline_px


@pytest.mark.parametrize(
    ("p0", "p1", "width", "fan_px", "grow"),
    [
        ((100.0, 200.0), (520.0, 260.0), 12.0, 60.0, (0.0, 28.0)),
        ((100.0, 200.0), (520.0, 260.0), 12.0, 60.0, (28.0, 0.0)),
        ((560.0, 300.0), (120.0, 180.0), 10.0, 50.0, (26.0, 0.0)),
    ],
)
def test_one_sided_end_fan_does_not_bend_the_end(
    p0: tuple[float, float],
    p1: tuple[float, float],
    width: float,
    fan_px: float,
    grow: tuple[float, float],
) -> None:
    """A fan on one side only at an end (the strip 10-12 px, the fan to 36-40 px, the other
    side straight): the centre runs on along the strip, not into the fan (it went 15 px
    off: the profiles did not reach the fan's edge, and the trends widened with it)."""
    mask, truth = _fan_mask(p0, p1, width, fan_px, *grow)
    err = centerline_errors(_fast(mask), truth, middle=0.96)
    assert err["max"] < 1.0 and err["endpoint"] < 1.5, err


@pytest.mark.parametrize("grow", [12.0, 16.0])
def test_symmetric_end_fan_keeps_the_middle(grow: float) -> None:
    """Both sides widen alike into a fan at an end, 13 px to 37-45 px: the midpoint, out to
    the tip (half the fan was beyond the profiles' reach: 5 px off to one side)."""
    mask, truth = _fan_mask((100.0, 240.0), (540.0, 240.0), 13.0, 60.0, grow, grow)
    err = centerline_errors(_fast(mask), truth, middle=0.96)
    assert err["max"] < 0.6 and err["endpoint"] < 1.0, err


def test_break_inside_one_blob_is_bridged() -> None:
    """A break the full width of the strip but for a 1 px thread along one edge: one blob,
    the stations in the gap are off the mask, and the line is bridged across it."""
    s = straight_seam((80.0, 200.0), (560.0, 200.0), 12.0)
    mask = s.mask.copy()
    rows = np.flatnonzero(mask[:, 320])
    mask[rows[0] : rows[-1], 300:316] = 0  # the last row stays: the thread
    assert len([c for c in components(binarize(mask)) if c.blob.area_px >= 60]) == 1
    err = centerline_errors(_fast(mask), s.centerline_px)
    assert err["max"] < 0.5, err


class _Strip:
    """A straight strip from ``start`` at ``angle`` and its mask, edited in the strip's own
    frame: ``t`` px along it from ``start``, ``n`` px across (to the left of travel)."""

    def __init__(self, start: tuple[float, float], angle: float, length: float, width: float):
        self.a = np.asarray(start, dtype=np.float64)
        self.d = np.array([np.cos(angle), np.sin(angle)])
        self.nrm = np.array([-self.d[1], self.d[0]])
        end = self.at(length, 0.0)
        self.seam = straight_seam((self.a[0], self.a[1]), (end[0], end[1]), width)
        self.mask = self.seam.mask.copy()

    def at(self, t: float, n: float) -> np.ndarray:
        out: np.ndarray = self.a + t * self.d + n * self.nrm
        return out

    def cut(self, t0: float, t1: float, n0: float, n1: float) -> None:
        box = np.array([self.at(t0, n0), self.at(t1, n0), self.at(t1, n1), self.at(t0, n1)])
        cv2.fillPoly(self.mask, [np.round(box).astype(np.int32)], 0)


@pytest.mark.parametrize("angle", [0.0, 0.4, 1.1])
@pytest.mark.parametrize("gap", [24, 40])
def test_break_joined_by_a_sliver_is_bridged_not_followed(angle: float, gap: int) -> None:
    """A model mask's break: the strip (14 px) goes on across it only in a 4 px sliver along
    one edge, as long as the width trend's window or longer. The sliver's stations are
    threads, and the break is bridged like one between pieces (Hermite from half a width
    back): following the sliver put the path 5 px off on a demo mask (frame015_corner2)."""
    length = 300.0 if angle > 1.0 else 440.0
    strip = _Strip((90.0, 120.0), angle, length, 14.0)
    strip.cut(0.5 * length - gap / 2, 0.5 * length + gap / 2, -9, 3)  # leaves 4 px along +n
    s, mask = strip.seam, strip.mask
    seam = centerline_from_mask(mask, options=PathOptions(fast=True))
    assert seam.pieces == 1
    err = centerline_errors(seam.centerline_px, s.centerline_px)
    assert err["max"] < 1.0, err


def test_break_between_pieces_is_joined_by_the_profile_method() -> None:
    """Separate pieces in line: their union is profiled as one strip, the break bridged."""
    s = random_seam(
        np.random.default_rng(3), squeeze_out=False, breaks=True, blobs=0, cut_by_border=False
    )
    seam = centerline_from_mask(s.mask, options=PathOptions(fast=True))
    assert seam.pieces == 2
    assert centerline_errors(seam.centerline_px, s.centerline_px)["max"] < 2.0


@pytest.mark.parametrize("angle", [0.0, 0.3, 0.9])
@pytest.mark.parametrize("slot", [3, 4])
def test_notched_stub_in_a_break_still_joins_the_pieces(angle: float, slot: int) -> None:
    """Two breaks with a short stub between them, a slot cut into the stub along the seam:
    the stub's two prongs look like the strip folding back across its axis. The stubs are
    joined by their convex hulls, so the path runs the whole seam (before: the main piece
    alone, 190 px of the seam left out at 0.3 rad; a demo mask, seed 11 frame011_corner2)."""
    length = 300.0 if angle > 0.8 else 440.0
    strip = _Strip((90.0, 120.0), angle, length, 14.0)
    c = 0.5 * length
    strip.cut(c - 20, c - 8, -10, 10)
    strip.cut(c + 8, c + 20, -10, 10)
    strip.cut(c - 9, c + 4, -slot / 2, slot / 2)
    s, mask = strip.seam, strip.mask
    seam = centerline_from_mask(mask, options=PathOptions(fast=True))
    assert seam.pieces == 3
    err = centerline_errors(seam.centerline_px, s.centerline_px)
    assert err["max"] < 0.5, err


@pytest.mark.parametrize("angle", [0.0, 0.3, 0.6])
@pytest.mark.parametrize("radius", [4, 6])
def test_blob_at_a_short_break_does_not_pull_the_bridge(angle: float, radius: int) -> None:
    """A 6 px break across a straight strip, a blob of melt stuck on one side of the end
    next to it: the stations on that end cap are bridged with the break, so the line stays
    on the strip's axis (a straight bridge that kept them: 1.5 px off at 0.6 rad, r 4)."""
    strip = _Strip((100.0, 240.0), angle, 420.0, 10.0)
    strip.cut(207, 213, -9, 9)
    b = np.round(strip.at(213 + radius, 5)).astype(int)
    s, mask = strip.seam, strip.mask
    cv2.circle(mask, (int(b[0]), int(b[1])), radius, int(mask.max()), -1)
    seam = centerline_from_mask(mask, options=PathOptions(fast=True))
    assert seam.pieces == 2
    err = centerline_errors(seam.centerline_px, s.centerline_px)
    assert err["max"] < 0.8, err


def test_strip_folding_back_is_handed_back() -> None:
    """A U-shaped strip folds back over its end-to-end axis: None, and with the fast option
    the mask gets the outline method's path."""
    s = arc_seam((320.0, 240.0), 120.0, (0.2, 0.2 + 1.3 * np.pi), 12.0)
    assert fast_strip_centerline(_main(s.mask), SIZE) is None
    fast = centerline_from_mask(s.mask, options=PathOptions(fast=True))
    slow = centerline_from_mask(s.mask, options=PathOptions(fast=False))
    np.testing.assert_array_equal(fast.centerline_px, slow.centerline_px)


def test_cut_by_the_border_ends_at_the_edge() -> None:
    s = straight_seam((300.0, 240.0), (700.0, 300.0), 10.0)
    line = _fast(s.mask)
    assert line[:, 0].max() == pytest.approx(639.5, abs=0.6)
    assert centerline_errors(line, s.centerline_px)["max"] < 0.5


@pytest.mark.parametrize("seed", range(6))
def test_random_seams_accuracy_with_the_fast_option(seed: int) -> None:
    s = random_seam(np.random.default_rng(1000 + seed))
    seam = centerline_from_mask(s.mask, options=PathOptions(fast=True))
    err = centerline_errors(seam.centerline_px, s.centerline_px)
    assert err["mean"] < 0.3 and err["p95"] < 1.2 and err["max"] < 2.0, err


@settings(max_examples=25, deadline=None, derandomize=True)
@given(st.integers(0, 2**31 - 1), st.integers(1, 3))
def test_ends_from_the_border_hull_are_the_pixels_ends(seed: int, pieces: int) -> None:
    """The farthest pair from the components' borders' hull (what the path uses) is the
    pixels' own, in the same order: the same coarse line, bit for bit."""
    rng = np.random.default_rng(seed)
    mask = np.zeros((480, 640), np.uint8)
    for _ in range(pieces):
        pts = rng.uniform((20, 20), (620, 460), size=(int(rng.integers(2, 5)), 2))
        cv2.polylines(mask, [pts.astype(np.int32)], False, 255, int(rng.integers(3, 15)))
    comps = components(binarize(mask))
    for c in comps:
        from_pixels = fpm._ends(fpm._pixels(c.crop))
        assert fpm._ends(np.empty((0, 2)), fpm._crop_hull([c], c.origin)) == from_pixels
    if len(comps) > 1:  # a union of pieces (the joined seam's crop)
        crop, origin = fpm._union(comps)
        hull = fpm._crop_hull(comps, origin)
        assert fpm._ends(np.empty((0, 2)), hull) == fpm._ends(fpm._pixels(crop))


@pytest.mark.parametrize("name", ["fin_and_fork", "hooked_ends"])
def test_model_mask_ends_do_not_hook(name: str) -> None:
    """Two first-look masks of the sim demo whose ends hooked 5-7 px off the seam: a fin at
    the outer corner that widens unevenly, a forked inner end. The ends now follow the strip's
    direction over two widths, and the path stays within 2 px of the seam over its length."""
    import json
    from pathlib import Path

    data = Path(__file__).parent / "data_seam_ends"
    mask = cv2.imread(str(data / f"{name}.png"), cv2.IMREAD_GRAYSCALE)
    truth = np.asarray(json.loads((data / f"{name}.json").read_text())["true_centerline_px"])
    line = centerline_from_mask(mask).centerline_px
    err = centerline_errors(line, truth, middle=1.0)
    assert err["max"] < 2.0 and err["mean"] < 0.3, err
