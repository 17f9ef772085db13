"""One compiled pass over a uint8 mask: its levels and the bounding box of its seam pixels.

seam_contour needs both before it traces anything: whether the mask is binary (lowest level
0, every non-zero pixel at the top level) and where the seam pixels lie (contours are traced
in that box only). OpenCV gives them in four full-image calls (minMaxLoc, countNonZero,
sumElems, boundingRect: ~0.1 ms on 640x480, boundingRect alone half of it, as it walks the
pixels one by one); here the per-row loops vectorise, and one pass does all (~0.02 ms).
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import NDArray


@njit(cache=True, nogil=True)
def _word_stats(word: np.uint64, base: int) -> tuple[int, int, int, int, int, int]:
    """(min, max, non-zero count, sum, first and last non-zero column) of a word's 8 bytes
    (little-endian: byte k is column base + k)."""
    lo, hi, count, total = 255, 0, 0, 0
    first, last = -1, -1
    for k in range(8):
        v = int((word >> np.uint64(8 * k)) & np.uint64(0xFF))
        lo = min(lo, v)
        hi = max(hi, v)
        if v:
            count += 1
            total += v
            if first < 0:
                first = base + k
            last = base + k
    return lo, hi, count, total, first, last


@njit(cache=True, nogil=True)
def levels_and_box(m: NDArray[np.uint8]) -> tuple[int, int, int, int, int, int, int, int]:
    """(low, high, non-zero count, sum of the values, x, y, w, h of the non-zero pixels'
    bounding box; w = h = 0 when there are none) of a C-contiguous 2-D uint8 array whose
    width is a multiple of 8. A seam mask is mostly zeros: it is read eight pixels at a
    time, and only the non-zero words byte by byte."""
    h, w = m.shape
    words = m.reshape(-1).view(np.uint64).reshape(h, w // 8)
    low, high = 255, 0
    count, total = 0, 0
    x0, x1, y0, y1 = w, -1, h, -1
    zero_words = 0
    for r in range(h):
        row = words[r]
        for c in range(w // 8):
            word = row[c]
            if word == 0:
                zero_words += 1
                continue
            lo, hi, n, t, first, last = _word_stats(word, 8 * c)
            low = min(low, lo)
            high = max(high, hi)
            count += n
            total += t
            x0 = min(x0, first)
            x1 = max(x1, last)
            y0 = min(y0, r)
            y1 = r
    if zero_words:
        low = 0
    if y1 < 0:
        return int(low), int(high), 0, 0, 0, 0, 0, 0
    return int(low), int(high), count, total, x0, y0, x1 - x0 + 1, y1 - y0 + 1
