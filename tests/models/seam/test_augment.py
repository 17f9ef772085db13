"""repaint_flash: the seam keeps its place and label, loses the look it had, stays visible."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from models.seam.augment import MIN_CONTRAST, AugmentConfig, redraw_flash, repaint_flash
from models.seam.refine import axis_from_mask
from models.seam.train import detector_sample
from tests.models.seam.strips import draw_sample


def _seam(seed: int) -> tuple[np.ndarray, np.ndarray]:
    img, mask = draw_sample(np.random.default_rng(seed), 320, 240, negative=False)
    return img, mask[None]


@pytest.mark.parametrize("seed", range(12))
def test_repaint_changes_only_the_flash_and_its_edge(seed: int) -> None:
    img, masks = _seam(seed)
    out = repaint_flash(img, masks, np.random.default_rng(seed))
    assert out.shape == img.shape and out.dtype == np.uint8
    near = cv2.dilate(masks[0], np.ones((9, 9), np.uint8)) > 0  # soft edges reach ~3 sigma
    assert np.array_equal(out[~near], img[~near])


@pytest.mark.parametrize("seed", range(12))
def test_repainted_flash_stands_out_from_its_surroundings(seed: int) -> None:
    img, masks = _seam(seed)
    out = repaint_flash(img, masks, np.random.default_rng(100 + seed)).astype(np.float32)
    core = cv2.erode(masks[0], np.ones((3, 3), np.uint8)) > 0
    ring = (cv2.dilate(masks[0], np.ones((11, 11), np.uint8)) > 0) & (
        cv2.dilate(masks[0], np.ones((3, 3), np.uint8)) == 0
    )
    grey = out.mean(axis=2)
    # the gain profile and texture move the mean a little; the colour itself is MIN_CONTRAST off
    assert abs(float(np.median(grey[core])) - float(np.median(grey[ring]))) > 0.5 * MIN_CONTRAST


def test_repaint_draws_many_looks() -> None:
    img, masks = _seam(3)
    core = masks[0] > 0
    means = [
        repaint_flash(img, masks, np.random.default_rng(s))[core].mean(axis=0) for s in range(30)
    ]
    grey = np.array(means).mean(axis=1)
    foil = float(np.median(img[cv2.dilate(masks[0], np.ones((11, 11), np.uint8)) == 0]))
    assert (grey > foil).any() and (grey < foil).any()  # lighter and darker than the foil
    assert np.ptp(grey) > 60


def test_no_seam_no_change_and_seeded() -> None:
    img, masks = _seam(5)
    assert repaint_flash(img, masks[:0], np.random.default_rng(0)) is img
    a = repaint_flash(img, masks, np.random.default_rng(7))
    b = repaint_flash(img, masks, np.random.default_rng(7))
    assert np.array_equal(a, b)


def test_repaint_off_draws_nothing_extra() -> None:
    """repaint_p 0 (every recipe before stage 7) leaves the random stream as it was."""
    img, masks = _seam(9)
    r1, r2 = np.random.default_rng(1), np.random.default_rng(1)
    detector_sample(img, masks, r1, AugmentConfig(), 160)
    detector_sample(img, masks, r2, AugmentConfig(repaint_p=0.0), 160)
    assert r1.random() == r2.random()


@pytest.mark.parametrize("seed", range(8))
def test_redraw_keeps_the_seam_line_and_labels_the_new_strip(seed: int) -> None:
    img, masks = _seam(seed)
    out, new = redraw_flash(img, masks, np.random.default_rng(seed))
    assert out.shape == img.shape and new.shape == (1, *masks.shape[1:])
    old_px, new_px = int(masks.sum()), int(new.sum())
    assert 0.4 * old_px < new_px < 2.5 * old_px
    # the new strip lies along the old one: every new pixel near the old mask
    near = cv2.dilate(masks[0], np.ones((25, 25), np.uint8)) > 0
    assert near[new[0] > 0].mean() > 0.97
    # and it is drawn where it is labelled: inside differs from the inpainted surroundings
    ring = (cv2.dilate(new[0], np.ones((9, 9), np.uint8)) > 0) & (
        cv2.dilate(new[0], np.ones((3, 3), np.uint8)) == 0
    )
    inside = cv2.erode(new[0], np.ones((3, 3), np.uint8)) > 0
    grey = out.astype(np.float32).mean(axis=2)
    assert abs(np.median(grey[inside]) - np.median(grey[ring])) > 10


def test_redraw_leaves_a_blob_or_no_seam_alone() -> None:
    img, masks = _seam(1)
    blob = np.zeros_like(masks)
    cv2.circle(blob[0], (160, 120), 20, 1, -1)
    out, m = redraw_flash(img, blob, np.random.default_rng(0))
    assert out is img and m is blob
    out, m = redraw_flash(img, masks[:0], np.random.default_rng(0))
    assert out is img


@pytest.mark.parametrize("seed", range(6))
def test_an_even_redraw_is_straight_and_evenly_wide(seed: int) -> None:
    img, masks = _seam(seed)
    _, new = redraw_flash(img, masks, np.random.default_rng(seed), even_p=1.0)
    axis = axis_from_mask(new[0])
    ys, xs = np.nonzero(new[0])
    rel = np.column_stack([xs, ys]) - [axis.cx, axis.cy]
    u, v = rel @ [axis.dx, axis.dy], rel @ [-axis.dy, axis.dx]
    lo, hi = np.percentile(u, [15, 85])  # away from the (maybe rounded) ends
    bins = np.arange(lo, hi, 6.0)
    which = np.digitize(u, bins)
    centres = [v[which == k].mean() for k in range(1, len(bins))]
    widths = [np.ptp(v[which == k]) for k in range(1, len(bins))]
    assert np.ptp(centres) < 1.5
    assert np.ptp(widths) < 3.0


@pytest.mark.parametrize("seed", range(6))
def test_a_faint_repaint_keeps_the_foils_colour_and_shades_its_flanks(seed: int) -> None:
    img, masks = _seam(seed)
    out = repaint_flash(img, masks, np.random.default_rng(seed), faint_p=1.0)
    near = cv2.dilate(masks[0], np.ones((9, 9), np.uint8)) > 0
    assert np.array_equal(out[~near], img[~near])
    grey = out.astype(np.float32).mean(axis=2)
    inside = cv2.erode(masks[0], np.ones((3, 3), np.uint8)) > 0
    ring = (cv2.dilate(masks[0], np.ones((11, 11), np.uint8)) > 0) & ~near
    # faint on average, against the >= MIN_CONTRAST of every other look ...
    assert abs(float(np.median(grey[inside]) - np.median(grey[ring]))) < MIN_CONTRAST
    # ... and seen by its shading: one flank lit, the other in shadow, so the grey level follows
    # the direction each flank faces (the distance transform's gradient); 0.1-0.7 without light
    dist = cv2.distanceTransform(masks[0], cv2.DIST_L2, 5)
    gy, gx = np.gradient(cv2.GaussianBlur(dist, (0, 0), 1.0))
    norm = np.hypot(gx, gy) + 1e-6
    flank = (masks[0] > 0) & (norm > 0.2)
    facing = np.column_stack(
        [np.ones(flank.sum()), gx[flank] / norm[flank], gy[flank] / norm[flank]]
    )
    fit = np.linalg.lstsq(facing, grey[flank], rcond=None)[0]
    assert float(np.hypot(fit[1], fit[2])) > 1.0
