"""The two points of a point set farthest apart: convex hull + rotating calipers, O(n log n).

The original method compared all pairs (O(n^2): 3.7 s for a 1,400-point contour in Python).
The farthest pair of a set is always a pair of convex-hull vertices that are *antipodal* (they
admit parallel supporting lines), and rotating calipers visit all O(h) antipodal pairs in one
sweep round the hull.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import ConvexHull, QhullError

Array = NDArray[np.float64]


def _cross(o: Array, a: Array, b: Array) -> float:
    return float((a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]))


def farthest_pair(points: Array) -> tuple[int, int, float]:
    """Indices (i, j) into ``points`` (n, 2) of the farthest pair, and their distance.

    Degenerate sets (fewer than 3 points, or all collinear) fall back to the extremes along
    the principal direction, which is exact for collinear points.
    """
    p = np.asarray(points, dtype=np.float64)
    if len(p) < 2:
        return 0, 0, 0.0
    try:
        hull = ConvexHull(p).vertices  # counter-clockwise, no repeated vertex
    except (QhullError, ValueError):
        centred = p - p.mean(axis=0)
        axis = np.linalg.svd(centred, full_matrices=False)[2][0]
        proj = centred @ axis
        i, j = int(np.argmin(proj)), int(np.argmax(proj))
        return i, j, float(np.linalg.norm(p[i] - p[j]))
    h = p[hull]
    m = len(h)
    best = (0, 0, -1.0)
    k = 1
    for i in range(m):
        a, b = h[i], h[(i + 1) % m]
        # advance k while the next vertex is farther from edge (a, b): the antipode of the edge
        while abs(_cross(a, b, h[(k + 1) % m])) > abs(_cross(a, b, h[k])):
            k = (k + 1) % m
        for cand in (i, (i + 1) % m):
            d = float(np.sum((h[cand] - h[k]) ** 2))
            if d > best[2]:
                best = (cand, k, d)
    i, j, d2 = best
    return int(hull[i]), int(hull[j]), float(np.sqrt(d2))


def farthest_pair_brute(points: Array) -> tuple[int, int, float]:
    """All-pairs reference (vectorised), for tests."""
    p = np.asarray(points, dtype=np.float64)
    d2 = ((p[:, None, :] - p[None, :, :]) ** 2).sum(axis=2)
    i, j = np.unravel_index(int(np.argmax(d2)), d2.shape)
    return int(i), int(j), float(np.sqrt(d2[i, j]))
