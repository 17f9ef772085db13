"""Curve steps of the planner: checks, B-spline smoothing, Douglas-Peucker, resampling.

All functions take and return (N, 3) float arrays in metres.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import splev, splprep
from scipy.spatial import cKDTree
from shapely.geometry import LineString

from app.errors import InputError

Array = NDArray[np.float64]
Index = NDArray[np.int64]


def as_points(points: ArrayLike, name: str = "points") -> Array:
    """(N, 3) finite float array, consecutive duplicates removed; InputError otherwise."""
    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3:
        raise InputError(f"{name}: expected an (N, 3) array of points in metres, got {p.shape}")
    if not np.all(np.isfinite(p)):
        raise InputError(f"{name}: expected finite coordinates, got NaN or inf")
    if len(p) == 0:
        raise InputError(f"{name}: expected at least 2 points, got none")
    step = np.linalg.norm(np.diff(p, axis=0), axis=1)
    keep = np.concatenate([[True], step > 1e-9])
    out: Array = p[keep]
    return out


def plane_frame(points: Array) -> tuple[Array, Array]:
    """Best-fit plane: (origin (3,), axes (3, 3) rows u, v, normal), from the 3x3 scatter
    matrix's eigenvectors (largest spread first)."""
    origin = points.mean(axis=0)
    centred = points - origin
    _, vectors = np.linalg.eigh(centred.T @ centred)
    axes: Array = vectors[:, ::-1].T.copy()
    if np.linalg.det(axes) < 0:
        axes[2] *= -1
    return origin, axes


def check_simple(points: Array, name: str = "points") -> None:
    """InputError when the path crosses or runs back over itself.

    Tested in the best-fit plane: a seam or bead path runs over a surface, so a crossing seen
    from along the surface normal is a real one.
    """
    origin, axes = plane_frame(points)
    flat = (points - origin) @ axes[:2].T
    if not LineString(flat).is_simple:
        raise InputError(f"{name}: expected a path that does not cross itself, got one that does")


@dataclass(frozen=True)
class Smoothed:
    """A smoothing spline sampled densely, with arc length and curvature."""

    points: Array  # (M, 3)
    tangents: Array  # (M, 3) unit
    curvature: Array  # (M,) 1/m
    s: Array  # (M,) arc length from the start
    u: Array  # (M,) spline parameter in [0, 1]
    input_u: Array  # (N,) parameter of each input point

    @property
    def length(self) -> float:
        return float(self.s[-1])


def smooth(points: Array, noise_m: float, dense_step_m: float) -> Smoothed:
    """Cubic B-spline smoothing (scipy splprep) with ``s = N * noise^2``.

    That smoothing factor lets the spline pass at about one noise sigma from each point, the
    usual choice when the noise level is known. Fewer than 4 points get a lower degree.
    """
    n = len(points)
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    chord = np.concatenate([[0.0], np.cumsum(seg)])
    u_in = chord / chord[-1]
    k = int(min(3, n - 1))
    try:
        tck, _ = splprep(points.T, u=u_in, k=k, s=n * noise_m**2)
    except (ValueError, TypeError) as exc:
        raise InputError(f"points: could not fit a smoothing spline ({exc})") from None
    m = int(np.clip(np.ceil(chord[-1] / dense_step_m), 50, 20000)) + 1
    u = np.linspace(0.0, 1.0, m)
    p = np.array(splev(u, tck)).T
    d1 = np.array(splev(u, tck, der=1)).T
    d2 = np.array(splev(u, tck, der=2)).T if k >= 2 else np.zeros_like(d1)
    speed = np.linalg.norm(d1, axis=1)
    if np.any(speed < 1e-12):
        raise InputError("points: the smoothed path stops (zero tangent); check for reversals")
    tangents = d1 / speed[:, None]
    curvature = np.linalg.norm(np.cross(d1, d2), axis=1) / speed**3
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
    return Smoothed(points=p, tangents=tangents, curvature=curvature, s=s, u=u, input_u=u_in)


def _dp_3d(points: Array, tol: float) -> Index:
    """Douglas-Peucker in 3D (iterative): indices of the kept points, ends included."""
    n = len(points)
    keep = np.zeros(n, dtype=bool)
    keep[0] = keep[-1] = True
    stack = [(0, n - 1)]
    while stack:
        i, j = stack.pop()
        if j <= i + 1:
            continue
        a, b = points[i], points[j]
        ab = b - a
        ab2 = float(ab @ ab)
        q = points[i + 1 : j] - a
        if ab2 < 1e-24:
            d = np.linalg.norm(q, axis=1)
        else:
            t = np.clip(q @ ab / ab2, 0.0, 1.0)
            d = np.linalg.norm(q - t[:, None] * ab, axis=1)
        k = int(np.argmax(d))
        if d[k] > tol:
            mid = i + 1 + k
            keep[mid] = True
            stack.append((i, mid))
            stack.append((mid, j))
    out: Index = np.flatnonzero(keep).astype(np.int64)
    return out


def douglas_peucker(points: Array, tol: float) -> Index:
    """Indices of the Douglas-Peucker vertices of a polyline, ends included.

    A planar path (every point within tol/10 of its best-fit plane, as a seam on a profile's
    top face is) is simplified by shapely in that plane. shapely measures distance in x-y
    only, so a path that leaves the plane (a bead over a curved part) is simplified by the
    3D algorithm written here instead: then the tolerance holds in space, not in a projection.
    """
    origin, axes = plane_frame(points)
    local = (points - origin) @ axes.T
    if float(np.max(np.abs(local[:, 2]))) <= tol / 10:
        simple = LineString(local[:, :2]).simplify(tol, preserve_topology=False)
        kept = np.asarray(simple.coords)
        # shapely keeps original vertices, in order: find them again by nearest neighbour
        _, found = cKDTree(local[:, :2]).query(kept)
        idx = np.asarray(found, dtype=np.int64)
        exact = np.allclose(local[idx, :2], kept, rtol=0.0, atol=1e-12)
        if exact and idx[0] == 0 and idx[-1] == len(points) - 1 and np.all(np.diff(idx) > 0):
            return idx
    return _dp_3d(points, tol)


def subdivide(points: Array, stations: Array, spacing: float) -> tuple[Array, Array]:
    """Split every segment longer than ``spacing`` into equal parts (uniform by arc length).

    ``stations`` (arc length on the smooth curve of each vertex) is interpolated alike, so the
    result's stations still increase. Returns the points and their stations.
    """
    out_p = [points[:1]]
    out_s = [stations[:1]]
    for i in range(len(points) - 1):
        a, b = points[i], points[i + 1]
        parts = max(1, int(np.ceil(float(np.linalg.norm(b - a)) / spacing - 1e-9)))
        t = np.arange(1, parts + 1, dtype=np.float64) / parts
        out_p.append(a + t[:, None] * (b - a))
        out_s.append(stations[i] + t * (stations[i + 1] - stations[i]))
    return np.concatenate(out_p), np.concatenate(out_s)


def point_to_polyline(points: Array, polyline: Array) -> Array:
    """Distance of each point (P, 3) to a polyline (M, 3)."""
    a = polyline[:-1]
    ab = polyline[1:] - a
    ab2 = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-24)
    out = np.empty(len(points))
    for i0 in range(0, len(points), 512):
        p = points[i0 : i0 + 512, None, :]
        t = np.clip(np.einsum("pmk,mk->pm", p - a, ab) / ab2, 0.0, 1.0)
        closest = a + t[..., None] * ab
        out[i0 : i0 + 512] = np.sqrt(((p - closest) ** 2).sum(axis=2)).min(axis=1)
    return out
