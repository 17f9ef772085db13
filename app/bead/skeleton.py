"""Bead points imaged to 2D, morphology, skeleton, ordered path, B-spline, Douglas–Peucker.

The bead mask lives in the chart raster of the part (app.bead.surface.Raster: 0.5 mm pixels
over the part's principal plane). Morphological closing and hole filling make it one solid
strip; its skeleton (scikit-image) is reduced to the longest end-to-end route (two
breadth-first sweeps over the skeleton graph give a tree's diameter), which drops the spurs a
blunt bead end or a notch grows. That route, in chart coordinates, is smoothed by a cubic
B-spline, extended along its end tangents to the bead's cap centres (as far as the mask stays
about half a width deep there) and resampled evenly.
"""

from __future__ import annotations

from collections import deque

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage
from scipy.interpolate import splev, splprep
from skimage.morphology import skeletonize

from app.bead.surface import Raster
from app.errors import NothingFoundError

Array = NDArray[np.float64]
Mask = NDArray[np.bool_]


def clean_mask(mask: Mask, min_area_px: int = 40) -> Mask:
    """Largest bead strip, closed and with holes filled (dropouts, the scanner's hole)."""
    m = ndimage.binary_closing(mask, structure=np.ones((3, 3)), iterations=2) | mask
    m = ndimage.binary_fill_holes(m)
    m = ndimage.binary_opening(m, structure=np.ones((3, 3)))
    lab, n = ndimage.label(m)
    if n == 0:
        raise NothingFoundError("no bead found: the bead mask is empty")
    areas = ndimage.sum_labels(np.ones_like(lab), lab, index=np.arange(1, n + 1))
    k = int(np.argmax(areas))
    if areas[k] < min_area_px:
        raise NothingFoundError(f"no bead found: largest bead region is {int(areas[k])} pixels")
    return np.asarray(lab == k + 1)


def _neighbours(pix: set[tuple[int, int]], p: tuple[int, int]) -> list[tuple[int, int]]:
    i, j = p
    return [
        (i + di, j + dj)
        for di in (-1, 0, 1)
        for dj in (-1, 0, 1)
        if (di or dj) and (i + di, j + dj) in pix
    ]


def _bfs_far(pix: set[tuple[int, int]], start: tuple[int, int]) -> tuple[tuple[int, int], dict]:  # type: ignore[type-arg]
    parent = {start: start}
    queue = deque([start])
    last = start
    while queue:
        last = queue.popleft()
        for q in _neighbours(pix, last):
            if q not in parent:
                parent[q] = last
                queue.append(q)
    return last, parent


def longest_route(skeleton: Mask) -> NDArray[np.int64]:
    """Pixels (K, 2) of the longest route through the skeleton, end to end, in order."""
    ii, jj = np.nonzero(skeleton)
    if len(ii) < 2:
        raise NothingFoundError("no bead found: the bead's skeleton is a single point")
    pix = set(zip(ii.tolist(), jj.tolist(), strict=True))
    a, _ = _bfs_far(pix, (int(ii[0]), int(jj[0])))
    b, parent = _bfs_far(pix, a)
    route = [b]
    while route[-1] != a:
        route.append(parent[route[-1]])
    return np.asarray(route, dtype=np.int64)


def _resample(points: Array, step: float) -> Array:
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    n = max(2, int(np.ceil(s[-1] / step)) + 1)
    t = np.linspace(0, s[-1], n)
    return np.column_stack([np.interp(t, s, points[:, k]) for k in range(points.shape[1])])


def smooth_route(points: Array, smoothing_m: float, step: float) -> Array:
    """Cubic smoothing B-spline through ordered chart points, resampled every ``step``."""
    pts = _resample(points, step)
    if len(pts) < 4:
        return pts
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    u = np.concatenate([[0.0], np.cumsum(seg)])
    u /= u[-1]
    tck, _ = splprep(pts.T, u=u, k=3, s=len(pts) * smoothing_m**2)
    dense = np.array(splev(np.linspace(0, 1, 4 * len(pts)), tck)).T
    return _resample(dense, step)


def extend_to_caps(path: Array, depth: NDArray[np.float64], raster: Raster, step: float) -> Array:
    """Extend both ends along their tangents while the mask stays ≥ 0.9 of the half-width deep.

    ``depth``: the mask's distance transform in metres. A bead ends in a cap whose centre is
    half a width from the end; the skeleton stops short of it (or turns into a spur, which
    the longest route keeps only in part), so the ends are carried out to it.
    """

    def depth_at(p: Array) -> float:
        i, j = raster.index(p[None])
        return float(depth[i[0], j[0]])

    out = [path]
    for end in (0, 1):
        pts = path if end == 1 else path[::-1]
        k = min(len(pts) - 1, max(1, int(round(4e-3 / step))))
        tangent = pts[-1] - pts[-1 - k]
        norm = float(np.linalg.norm(tangent))
        if norm < 1e-9:
            continue
        tangent /= norm
        half = np.median([depth_at(p) for p in pts[-1 - k :]])
        ext = []
        p = pts[-1].copy()
        for _ in range(int(20e-3 / step)):
            q = p + tangent * step
            if depth_at(q) < 0.9 * half:
                break
            ext.append(q)
            p = q
        if ext:
            e = np.asarray(ext)
            out = [*out, e] if end == 1 else [e[::-1], *out]
    return np.concatenate(out) if len(out) > 1 else path


def douglas_peucker(points: Array, tol: float) -> NDArray[np.int64]:
    """Indices of the Douglas–Peucker vertices (shared planner's when present)."""
    try:
        from app.planning.curve import douglas_peucker as dp

        return np.asarray(dp(points, tol), dtype=np.int64)
    except ImportError:  # pragma: no cover - the planner is part of this product
        from shapely.geometry import LineString

        kept = np.asarray(LineString(points[:, :2]).simplify(tol).coords)
        return np.asarray([int(np.argmin(np.linalg.norm(points[:, :2] - c, axis=1))) for c in kept])


def centerline_chart(
    mask: Mask, raster: Raster, step: float = 0.5e-3, smoothing_m: float = 0.3e-3
) -> Array:
    """Ordered chart points (K, 2) along the middle of the bead mask, end to end."""
    solid = clean_mask(mask)
    depth = ndimage.distance_transform_edt(solid) * raster.px
    skel = skeletonize(solid)
    route = longest_route(skel)
    uv = raster.centres(route[:, 0].astype(float), route[:, 1].astype(float))
    # Drop the route's last pixels at each end: that is where spurs bend towards corners.
    half = float(np.median(depth[route[:, 0], route[:, 1]]))
    trim = int(round(half / raster.px * 0.7))
    if len(uv) > 2 * trim + 8:
        uv = uv[trim : len(uv) - trim]
    path = smooth_route(uv, smoothing_m, step)
    path = extend_to_caps(path, depth, raster, step)
    return smooth_route(path, smoothing_m * 0.3, step)
