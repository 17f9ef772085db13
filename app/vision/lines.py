"""2D lines: Hough output in a usable form, direction clustering without the 0/π wrap,
least-squares fits with outlier rejection, intersections, and sub-pixel edge points.

A line is kept in normal form ``n · p = c`` with ``n`` a unit normal. Its direction
``d = (-n_y, n_x)`` and the angle ``theta`` of ``n`` are defined only modulo π for an
undirected line, which is why direction clustering works on ``(cos 2θ, sin 2θ)``: there lines
at 1° and 179° sit next to each other instead of at the two ends of the range.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Line2:
    """An undirected line ``normal · p = offset`` (``normal`` unit length)."""

    normal: Array
    offset: float

    @staticmethod
    def from_point_direction(point: Array, direction: Array) -> Line2:
        d = np.asarray(direction, dtype=np.float64)
        d = d / np.linalg.norm(d)
        n = np.array([-d[1], d[0]])
        return Line2(n, float(n @ np.asarray(point, dtype=np.float64)))

    @staticmethod
    def from_rho_theta(rho: float, theta: float) -> Line2:
        """OpenCV Hough form: ``x cos θ + y sin θ = ρ``."""
        return Line2(np.array([np.cos(theta), np.sin(theta)]), float(rho))

    @property
    def direction(self) -> Array:
        return np.array([-self.normal[1], self.normal[0]])

    @property
    def angle(self) -> float:
        """Direction angle in [0, π)."""
        d = self.direction
        return float(np.arctan2(d[1], d[0]) % np.pi)

    def signed_distance(self, points: Array) -> Array:
        out: Array = np.asarray(points, dtype=np.float64) @ self.normal - self.offset
        return out

    def foot(self, point: Array) -> Array:
        """The point of the line nearest ``point``."""
        p = np.asarray(point, dtype=np.float64)
        out: Array = p - self.signed_distance(p[None])[0] * self.normal
        return out


def doubled_angle_embedding(angles: Array) -> Array:
    """Undirected angles (radians, any range) to unit vectors (cos 2θ, sin 2θ), shape (n, 2)."""
    a = np.asarray(angles, dtype=np.float64)
    return np.stack([np.cos(2 * a), np.sin(2 * a)], axis=-1)


def angle_difference(a: float | Array, b: float | Array) -> Array:
    """Smallest difference between undirected angles, in [0, π/2]."""
    d = np.abs((np.asarray(a) - np.asarray(b)) % np.pi)
    out: Array = np.minimum(d, np.pi - d)
    return out


def cluster_directions(
    angles: Array, weights: Array, k: int, seed: int = 0
) -> tuple[NDArray[np.int32], Array]:
    """k-means on the doubled-angle embedding, each line repeated by its weight.

    Returns (label per line, centre angle per cluster in [0, π)). Weights enter as the
    cluster centres' weighted means, computed here after OpenCV's (unweighted) labelling.
    """
    n = len(angles)
    k = max(1, min(k, n))
    emb = doubled_angle_embedding(angles).astype(np.float32)
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 50, 1e-4)
    cv2.setRNGSeed(seed)
    _, labels, _ = cv2.kmeans(emb, k, None, criteria, 5, cv2.KMEANS_PP_CENTERS)
    labels = labels.ravel().astype(np.int32)
    centres = np.zeros(k)
    w = np.asarray(weights, dtype=np.float64)
    for j in range(k):
        m = labels == j
        if not np.any(m):
            continue
        v = (emb[m].astype(np.float64) * w[m, None]).sum(axis=0)
        centres[j] = (np.arctan2(v[1], v[0]) / 2.0) % np.pi
    return labels, centres


def fit_line(points: Array, weights: Array | None = None) -> Line2:
    """Total least squares line through points (n >= 2)."""
    p = np.asarray(points, dtype=np.float64)
    w = np.ones(len(p)) if weights is None else np.asarray(weights, dtype=np.float64)
    centre = (p * w[:, None]).sum(axis=0) / w.sum()
    q = (p - centre) * np.sqrt(w)[:, None]
    _, _, vt = np.linalg.svd(q, full_matrices=False)
    n = vt[1]
    return Line2(n, float(n @ centre))


def fit_line_robust(
    points: Array, threshold: float, iterations: int = 4
) -> tuple[Line2, NDArray[np.bool_]]:
    """Least squares with iterative rejection of points farther than ``threshold`` (and than
    3 robust sigmas), then a Tukey-weighted final fit. Returns the line and the inlier mask."""
    p = np.asarray(points, dtype=np.float64)
    inliers = np.ones(len(p), dtype=bool)
    line = fit_line(p)
    for _ in range(iterations):
        r = np.abs(line.signed_distance(p))
        sigma = 1.4826 * float(np.median(r[inliers])) + 1e-9
        new = r < min(threshold, max(3.0 * sigma, 0.25 * threshold))
        if new.sum() < 2:
            break
        line = fit_line(p[new])
        if np.array_equal(new, inliers):
            break
        inliers = new
    r = line.signed_distance(p)
    sigma = 1.4826 * float(np.median(np.abs(r[inliers]))) + 1e-9
    c = 4.685 * sigma
    w = np.where(np.abs(r) < c, (1 - (r / c) ** 2) ** 2, 0.0)
    if np.count_nonzero(w) >= 2:
        line = fit_line(p[w > 0], w[w > 0])
    return line, inliers


def intersect(a: Line2, b: Line2) -> Array | None:
    """The intersection point, or None when the lines are (nearly) parallel."""
    A = np.stack([a.normal, b.normal])
    if abs(np.linalg.det(A)) < 1e-9:
        return None
    out: Array = np.linalg.solve(A, np.array([a.offset, b.offset]))
    return out


def subpixel_edges_along_normals(
    gray: NDArray[np.float32],
    points: Array,
    normals: Array,
    lo: float,
    hi: float,
    step: float = 0.5,
    sign: float = 0.0,
    min_strength: float = 0.0,
) -> tuple[Array, Array, Array]:
    """Strongest intensity step along each normal, to sub-pixel.

    For every sample point (n, 2) the image is interpolated along ``p + s·normal`` for
    ``s`` in [lo, hi] and differentiated; the largest step (with the given ``sign`` of
    dI/ds when ``sign`` is non-zero) is located by a parabola through its three samples.
    Returns (edge points (m, 2), their strengths (m,), index of their sample (m,)) for the
    samples whose step is at least ``min_strength`` grey levels per pixel and lies inside
    the range (not at its end, where the true maximum may be outside).
    """
    s = np.arange(lo, hi + 1e-9, step)
    p = np.asarray(points, dtype=np.float64)
    nrm = np.asarray(normals, dtype=np.float64)
    coords = p[:, None, :] + s[None, :, None] * nrm[:, None, :]
    map_x = coords[..., 0].astype(np.float32)
    map_y = coords[..., 1].astype(np.float32)
    # cubic: the derivative of a bilinear interpolant is piecewise constant between pixels,
    # which pulls the located step towards pixel centres by up to ~0.15 px
    prof = cv2.remap(gray, map_x, map_y, cv2.INTER_CUBIC, borderMode=cv2.BORDER_REPLICATE)
    prof = prof.astype(np.float64)
    deriv = (prof[:, 2:] - prof[:, :-2]) / (2 * step)  # at s[1:-1]
    score = deriv * sign if sign != 0.0 else np.abs(deriv)
    j = np.argmax(score, axis=1)
    rows = np.arange(len(p))
    ok = (j > 0) & (j < score.shape[1] - 1)
    jc = np.clip(j, 1, score.shape[1] - 2)
    f0, f1, f2 = score[rows, jc - 1], score[rows, jc], score[rows, jc + 1]
    denom = f0 - 2 * f1 + f2
    with np.errstate(divide="ignore", invalid="ignore"):
        delta = np.where(denom < 0, 0.5 * (f0 - f2) / denom, 0.0)
    delta = np.clip(delta, -0.5, 0.5)
    offset = s[1:-1][jc] + delta * step
    strength = f1
    ok &= strength >= min_strength
    edge = p + offset[:, None] * nrm
    return edge[ok], strength[ok], rows[ok]


def oriented_hough(
    edges: NDArray[np.uint8],
    gx: NDArray[np.float32],
    gy: NDArray[np.float32],
    min_votes: int,
    max_lines: int,
    theta_step_deg: float = 0.5,
    spread_deg: float = 2.0,
) -> list[tuple[Line2, int]]:
    """Standard (ρ, θ) Hough transform in which each edge pixel votes only near its own
    gradient direction (O'Gorman & Clowes).

    Plain Hough lets every pixel vote for all θ, so a dense bundle of parallel edges (a wall
    band, a shadow, a ruler) also makes a fan of strong false lines through it; restricting
    the vote to ±``spread_deg`` of the pixel's gradient removes that fan and keeps nearby
    parallel lines apart. Peaks are local maxima over ±2° and ±1 px. Returns (line, votes),
    strongest first.
    """
    rows, cols = np.nonzero(edges)
    if rows.size == 0:
        return []
    x = cols.astype(np.float64)
    y = rows.astype(np.float64)
    phi = np.arctan2(gy[rows, cols], gx[rows, cols]).astype(np.float64) % np.pi
    n_theta = int(round(180.0 / theta_step_deg))
    step = np.pi / n_theta
    k = int(round(spread_deg / theta_step_deg))
    h, w = edges.shape
    rho_max = int(np.ceil(np.hypot(h, w))) + 1
    n_rho = 2 * rho_max + 1
    base = np.rint(phi / step).astype(np.int64)
    acc = np.zeros(n_theta * n_rho, dtype=np.float64)
    for dk in range(-k, k + 1):
        ti = (base + dk) % n_theta
        th = ti * step
        rho = np.rint(x * np.cos(th) + y * np.sin(th)).astype(np.int64) + rho_max
        acc += np.bincount(ti * n_rho + rho, minlength=acc.size)
    A = acc.reshape(n_theta, n_rho).astype(np.float32)
    # wrap θ so that peaks near 0 and π compare with each other (ρ flips sign there)
    pad = 4
    wrapped = np.concatenate([A[-pad:, ::-1], A, A[:pad, ::-1]], axis=0)
    dil = cv2.dilate(wrapped, np.ones((2 * pad + 1, 3), np.uint8))[pad:-pad]
    peaks = np.flatnonzero(((dil <= A) & (min_votes <= A)).ravel())
    if peaks.size == 0:
        return []
    votes = A.ravel()[peaks]
    order = np.argsort(-votes)[:max_lines]
    out = []
    for p in peaks[order]:
        ti, ri = divmod(int(p), n_rho)
        out.append((Line2.from_rho_theta(float(ri - rho_max), ti * step), int(A.ravel()[p])))
    return out
