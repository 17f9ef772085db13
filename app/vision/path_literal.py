"""The original path algorithm (Module 3 of the window-cleaning method), kept as written there,
for the benchmark only.

The mask's largest contour (pixel centres, ``cv2.findContours``); the two contour points
farthest apart, found by comparing all pairs in a double loop over OpenCV's contour array
(every ordered pair, element access as in a direct Python transcription; this is what the
"3.7 s for a 1,400-point contour" in docs/MEASURED is the cost of); then from the start index j the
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
    contour = max(contours, key=cv2.contourArea)  # OpenCV's (n, 1, 2) int32 array
    n = len(contour)
    # all pairs, as the method does (every ordered pair, element by element): the two points
    # farthest apart are start and end
    best = -1.0
    start = end = 0
    for i in range(n):
        for j in range(n):
            d = math.sqrt(
                (contour[i][0][0] - contour[j][0][0]) ** 2
                + (contour[i][0][1] - contour[j][0][1]) ** 2
            )
            if d > best:
                best, start, end = d, i, j
    # walk from the start index both ways round the contour, midpoint by midpoint
    pts = contour.reshape(-1, 2).astype(np.float64)
    path = [(float(pts[start][0]), float(pts[start][1]))]
    for k in range(1, n):
        a = pts[(start + k) % n]
        b = pts[(start - k) % n]
        path.append(((a[0] + b[0]) / 2.0, (a[1] + b[1]) / 2.0))
        if (start + k) % n == end or (start - k) % n == end:
            break
    return np.asarray(path, dtype=np.float64)
