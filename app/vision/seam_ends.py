"""The two points of a point set farthest apart: convex hull + rotating calipers, O(n log n).

The original method compared all pairs (O(n^2): 3.7 s for a 1,400-point contour in Python).
The farthest pair of a set is always a pair of convex-hull vertices that are *antipodal* (they
admit parallel supporting lines), and rotating calipers visit all O(h) antipodal pairs in one
sweep round the hull. A seam outline's hull has only 30-80 vertices, and there comparing all
hull pairs in one vectorised step (O(h^2) on a tiny h, ~10 us) beats the scalar sweep (~100 us
in Python); hulls above ``_BRUTE_HULL`` vertices take the sweep.
"""

from __future__ import annotations

import cv2
import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]

# Up to this many hull vertices all hull pairs are compared at once (an outline's hull has
# 30-80); beyond it the O(h) calipers sweep.
_BRUTE_HULL = 256


def farthest_pair(points: Array) -> tuple[int, int, float]:
    """Indices (i, j) into ``points`` (n, 2) of the farthest pair, and their distance.

    Degenerate sets (fewer than 3 points, or all collinear) fall back to the extremes along
    the principal direction, which is exact for collinear points.
    """
    p = np.asarray(points, dtype=np.float64)
    if len(p) < 2:
        return 0, 0, 0.0
    # OpenCV's hull (Sklansky): ~0.05 ms on a 1,000-point outline and no spikes; scipy's
    # qhull showed occasional 10+ ms calls on the same outlines
    hull = cv2.convexHull(p.astype(np.float32), returnPoints=False).ravel()
    if len(hull) < 3:
        centred = p - p.mean(axis=0)
        axis = np.linalg.svd(centred, full_matrices=False)[2][0]
        proj = centred @ axis
        i, j = int(np.argmin(proj)), int(np.argmax(proj))
        return i, j, float(np.linalg.norm(p[i] - p[j]))
    if len(hull) <= _BRUTE_HULL:
        # A seam outline's hull has a few dozen vertices: comparing all pairs of *hull*
        # vertices is one small vectorised step, far cheaper than the scalar sweep below
        # (the farthest pair is always a pair of hull vertices, so this is exact).
        hp = p[hull]
        d2 = (hp[:, None, 0] - hp[None, :, 0]) ** 2 + (hp[:, None, 1] - hp[None, :, 1]) ** 2
        a, b = divmod(int(np.argmax(d2)), len(hull))
        return int(hull[a]), int(hull[b]), float(np.sqrt(d2[a, b]))
    return _calipers(p, hull)


def _calipers(p: Array, hull: NDArray[np.intp]) -> tuple[int, int, float]:
    """Rotating calipers round the hull ``p[hull]`` (counter-clockwise or clockwise)."""
    # plain floats: the sweep is a short scalar loop, and numpy indexing would dominate it
    xs: list[float] = p[hull, 0].tolist()
    ys: list[float] = p[hull, 1].tolist()
    m = len(xs)

    def area2(i: int, j: int, k: int) -> float:  # twice the triangle's area, unsigned
        return abs((xs[j] - xs[i]) * (ys[k] - ys[i]) - (ys[j] - ys[i]) * (xs[k] - xs[i]))

    best_i, best_j, best_d2 = 0, 0, -1.0
    k = 1
    for i in range(m):
        i1 = (i + 1) % m
        # advance k while the next vertex is farther from edge (i, i1): the edge's antipode
        while area2(i, i1, (k + 1) % m) > area2(i, i1, k):
            k = (k + 1) % m
        for cand in (i, i1):
            d2 = (xs[cand] - xs[k]) ** 2 + (ys[cand] - ys[k]) ** 2
            if d2 > best_d2:
                best_i, best_j, best_d2 = cand, k, d2
    return int(hull[best_i]), int(hull[best_j]), float(np.sqrt(best_d2))


def farthest_pair_brute(points: Array) -> tuple[int, int, float]:
    """All-pairs reference (vectorised), for tests."""
    p = np.asarray(points, dtype=np.float64)
    d2 = ((p[:, None, :] - p[None, :, :]) ** 2).sum(axis=2)
    i, j = np.unravel_index(int(np.argmax(d2)), d2.shape)
    return int(i), int(j), float(np.sqrt(d2[i, j]))
