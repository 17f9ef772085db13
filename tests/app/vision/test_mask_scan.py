"""The compiled mask scan against OpenCV's own reductions, and seam_image's checks."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from app.errors import InputError
from app.vision.mask_scan import levels_and_box
from app.vision.seam_contour import binarize, seam_image


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    h=st.integers(1, 40),
    words=st.integers(1, 12),
    density=st.sampled_from([0.0, 0.001, 0.05, 0.5, 1.0]),
    top=st.sampled_from([1, 7, 255]),
    grey=st.booleans(),
)
def test_levels_and_box_match_opencv(
    seed: int, h: int, words: int, density: float, top: int, grey: bool
) -> None:
    rng = np.random.default_rng(seed)
    m = np.where(rng.random((h, 8 * words)) < density, top, 0).astype(np.uint8)
    if grey and m.any():
        m[tuple(np.argwhere(m)[0])] = 3  # a third level
    low, high, count, total, x, y, w, hh = levels_and_box(m)
    lo_cv, hi_cv, _, _ = cv2.minMaxLoc(m)
    assert (low, high) == (int(lo_cv), int(hi_cv))
    assert count == cv2.countNonZero(m)
    assert total == int(m.sum(dtype=np.int64))
    assert (x, y, w, hh) == cv2.boundingRect(m)


def test_seam_image_keeps_a_uint8_mask_and_gives_its_box() -> None:
    m = np.zeros((48, 64), np.uint8)
    m[10:20, 5:40] = 255
    image, box = seam_image(m)
    assert image is m or np.shares_memory(image, m)  # no copy on the fast path
    assert box == (5, 10, 35, 10)
    assert set(np.unique(binarize(m))) == {0, 1}


@pytest.mark.parametrize("width", [64, 61])  # the compiled scan, and OpenCV's (width % 8)
def test_seam_image_rejects_grey_and_one_level(width: int) -> None:
    m = np.zeros((30, width), np.uint8)
    with pytest.raises(InputError, match="only the level 0"):
        seam_image(m)
    m[5:9, 3:20] = 200
    m[6, 4] = 100
    with pytest.raises(InputError, match="2 levels"):
        seam_image(m)
    m[:] = 200
    with pytest.raises(InputError, match="only the level 200"):
        seam_image(m)
