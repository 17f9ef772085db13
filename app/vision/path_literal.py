"""The original path algorithm (Module 3 of the window-cleaning method), kept as written there,
for the benchmark only.

The mask's largest contour (pixel centres, ``cv2.findContours``); the two contour points
farthest apart, found by comparing all pairs in a double loop; then from the start index j the
midpoints of contour points j+k and j-k for k = 1, 2, ... until the end point is reached
("greedy": one step at a time, by index, not by distance). Its faults are what the product's
method (app.vision.seam_path) fixes: O(n^2) ends, and index pairing that drifts along a curve
because the strip's two sides have different lengths (and contour points differ in spacing).
"""

from __future__ import annotations

import math

import cv2
import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


def literal_centerline(mask: NDArray[np.generic]) -> Array:
    """Centerline (N, 2) [u, v] of the largest blob in a binary mask, by the original method."""
    binary = (np.asarray(mask) != 0).astype(np.uint8)
    contours, _ = cv2.findContours(binary, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    if not contours:
        raise ValueError("mask: no contour")
    contour = max(contours, key=cv2.contourArea).reshape(-1, 2).tolist()
    n = len(contour)
    # all pairs, as the method does: the two points farthest apart are start and end
    best = -1.0
    start = end = 0
    for i in range(n):
        xi, yi = contour[i]
        for j in range(i + 1, n):
            xj, yj = contour[j]
            d = math.hypot(xi - xj, yi - yj)
            if d > best:
                best, start, end = d, i, j
    # walk from the start index both ways round the contour, midpoint by midpoint
    path = [(float(contour[start][0]), float(contour[start][1]))]
    for k in range(1, n):
        a = contour[(start + k) % n]
        b = contour[(start - k) % n]
        path.append(((a[0] + b[0]) / 2.0, (a[1] + b[1]) / 2.0))
        if (start + k) % n == end or (start - k) % n == end:
            break
    return np.asarray(path, dtype=np.float64)
