"""The seam's centerline from its mask, and back-projection of it into the robot base frame.

Method (Module 3 of the window-cleaning method, made exact and fast):

1. Check the mask is binary; take its connected components; the seam is the largest elongated
   one (others are reported); fill its holes.
2. Sub-pixel outline (``seam_contour.outline``): marching squares at 0.5 on the lightly
   smoothed mask, so the outline lies between pixels, on the strip's true edge.
3. Ends: the outline's farthest pair (convex hull + rotating calipers, ``seam_ends``) splits it
   into the strip's two sides.
4. First centerline: the two sides resampled to the same number of points by arc length and
   paired index by index (the original greedy midpoint walk, with the pairing made fair).
5. Refinement: arc-length pairing is biased on curves (the outer side is longer), so each side
   is instead paired *across the strip*: every outline point is projected onto the current
   smooth centerline (its foot gives a station ``s``, its signed distance an offset ``d``);
   per station the two sides' offsets are averaged and the centerline moved by that mean along
   its normal. Two or three rounds converge to well under a tenth of a pixel.
   Points on the image border (a cut, not an edge) and on the end caps (their outline runs
   across the strip) are left out of the pairing.
6. Ends: the centerline is extended along its end tangent to where it meets the outline, so
   it runs tip to tip (for a strip the image cuts: to the image edge).
7. Where the strip is broken into collinear pieces the pieces are joined, end to end, when the
   gap is short and the pieces line up; the joined line is refined against all the pieces'
   outlines at once (each piece's sides count right up to the gap) and each gap is closed by
   a cubic Hermite curve that continues the pieces' directions.

Speed: the work is on a blob's crop of a few thousand pixels, where OpenCV's thread pool costs
more than it shares out: run it single-threaded (``cv2.setNumThreads(1)``, as ``seampath path``,
the cycle's workers and bench_path do): 1.9 ms a mask against 3.5 ms with 2 threads.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree
from shapely.geometry import LineString

from app.errors import InputError, NothingFoundError
from app.vision.seam_contour import Component, Outline, components, outline, seam_image
from app.vision.seam_ends import farthest_pair
from app.vision.seam_fastpath import JoinRules, fast_seam_centerline
from app.vision.smoothing import gaussian_kernel

Array = NDArray[np.float64]

_COS_SIDE = np.cos(np.deg2rad(35.0))  # outline points steeper than this to the path: end cap


def gaussian_filter1d(values: Array, sigma: float, mode: str = "nearest") -> Array:
    """1-D Gaussian smoothing of a short signal ("nearest" or "constant" zero padding).

    The same as scipy.ndimage.gaussian_filter1d (truncate 4) for these modes; written out
    because the path calls it dozens of times on a few hundred samples, where scipy's
    per-call set-up costs more than the convolution.
    """
    k = gaussian_kernel(round(float(sigma), 3))
    r = (len(k) - 1) // 2
    n = len(values)
    padded = np.empty(n + 2 * r)
    padded[r : r + n] = values
    if mode == "nearest":
        padded[:r] = values[0]
        padded[r + n :] = values[-1]
    else:
        padded[:r] = 0.0
        padded[r + n :] = 0.0
    out: Array = np.convolve(padded, k, mode="valid")
    return out


def _smooth_rows(rows: Array, sigma: float, mode: str = "nearest") -> Array:
    """gaussian_filter1d of each row of a (k, n) array, in one convolution.

    The rows are padded one after another into one signal: every output's window stays
    inside its own row's padding, so each row's result is exactly its own filter's.
    """
    k = gaussian_kernel(round(float(sigma), 3))
    r = (len(k) - 1) // 2
    m, n = rows.shape
    padded = np.empty((m, n + 2 * r))
    padded[:, r : r + n] = rows
    if mode == "nearest":
        padded[:, :r] = rows[:, :1]
        padded[:, r + n :] = rows[:, -1:]
    else:
        padded[:, :r] = 0.0
        padded[:, r + n :] = 0.0
    flat = np.empty(m * (n + 2 * r))
    flat[: m * (n + 2 * r) - 2 * r] = np.convolve(padded.ravel(), k, mode="valid")
    out: Array = flat.reshape(m, n + 2 * r)[:, :n]
    return out


def _smooth_xy(poly: Array, sigma: float, mode: str = "nearest") -> Array:
    """gaussian_filter1d on both columns of an (n, 2) polyline."""
    out: Array = _smooth_rows(poly.T, sigma, mode).T
    return out


@dataclass(frozen=True)
class PathOptions:
    """Tuning of the centerline extraction (pixels)."""

    spacing_px: float = 1.0  # output and working resolution along the path
    min_area_px: int = 60  # smaller blobs are noise, not a seam
    min_length_px: float = 20.0  # shorter than this is not a seam to clean
    min_elongation: float = 2.5  # length / mean width: a seam is a strip
    outline_sigma_px: float = 0.7  # smoothing before marching squares
    offset_sigma_px: float = 3.0  # smoothing of the centre offset along the path
    iterations: int = 2  # rounds of cross-strip re-pairing (a third changes < 0.01 px)
    # one-sided bumps (blobs stuck to the strip, see _bump_robust_mid): width excess above
    # the robust width trend at these smoothing scales, counted beyond ``bump_tol_px``
    bump_sigmas_px: tuple[float, ...] = (5.0, 15.0)
    bump_tol_px: float = 0.7
    bump_one_sided: float = 0.3  # long-scale runs: calmer side's excess under this share
    bump_margin_px: float = 2.0  # a side may stand out this much more than the other
    join_gap_px: float = 40.0  # longest break bridged to a short blob (direction unknown)
    # longest break bridged between elongated pieces that line up: flash can be missing over
    # a long stretch (a partly cleaned seam), and the path should still follow the whole seam
    join_long_gap_px: float = 250.0
    join_angle_deg: float = 25.0  # pieces must line up to within this
    # the vectorised normal-profile method (seam_fastpath) instead of the outline pairing:
    # more accurate on real masks and about twice as fast; it hands back to the outline
    # method where it does not apply (a strip that folds back over its end-to-end axis)
    fast: bool = True


@dataclass(frozen=True)
class SeamPath:
    """An ordered centerline in pixels ([u, v], pixel centres at integers)."""

    centerline_px: Array  # (N, 2), end to end, ``spacing_px`` apart
    length_px: float
    width_px: float  # median strip width
    touches_border: bool  # the image cuts the seam: one end is the image edge
    holes_filled: int
    pieces: int  # components joined into this seam (1 unless the seam has breaks)
    blobs_ignored: list[dict[str, Any]] = field(default_factory=list)
    ms: float = 0.0

    def to_json(self) -> dict[str, Any]:
        return {
            "centerline_px": np.round(self.centerline_px, 3).tolist(),
            "length_px": round(self.length_px, 3),
            "ms": round(self.ms, 3),
            "width_px": round(self.width_px, 3),
            "touches_border": self.touches_border,
            "pieces": self.pieces,
            "holes_filled": self.holes_filled,
            "blobs_ignored": self.blobs_ignored,
        }


# --- polyline helpers --------------------------------------------------------------------


# The helpers below are called a few dozen times per mask on a few hundred points, where
# numpy's per-call overhead is most of the cost: they are written with as few calls as the
# arithmetic allows (np.linalg.norm, np.gradient, np.linspace and np.median each cost more in
# set-up than in arithmetic here).


def _median(values: Array) -> float:
    """np.median of a 1-D array, without its generic set-up."""
    a = np.sort(values)
    n = len(a)
    if n % 2:
        return float(a[n // 2])
    return float((a[n // 2 - 1] + a[n // 2]) / 2)


def _norms(vec: Array) -> Array:
    """Row lengths of an (n, 2) array."""
    out: Array = np.sqrt(vec[:, 0] * vec[:, 0] + vec[:, 1] * vec[:, 1])
    return out


def arc_length(poly: Array) -> Array:
    """Cumulative arc length (n,) of a polyline (n, 2)."""
    out = np.zeros(len(poly))
    if len(poly) > 1:
        np.cumsum(_norms(poly[1:] - poly[:-1]), out=out[1:])
    return out


def resample(
    poly: Array, spacing: float | None = None, count: int | None = None, s: Array | None = None
) -> Array:
    """Resample a polyline uniformly by arc length, ends kept (``s``: its arc_length)."""
    if s is None:
        s = arc_length(poly)
    if s[-1] <= 0:
        return poly[:1].copy()
    n = count if count is not None else max(2, int(round(s[-1] / float(spacing or 1.0))) + 1)
    if n < 2:
        return poly[:1].copy()
    t = np.arange(n) * (s[-1] / (n - 1))  # np.linspace(0, L, n), bit for bit
    t[-1] = s[-1]
    out = np.empty((n, 2))
    out[:, 0] = np.interp(t, s, poly[:, 0])
    out[:, 1] = np.interp(t, s, poly[:, 1])
    return out


def _frames(poly: Array) -> tuple[Array, Array]:
    """Unit tangents (central differences, one-sided at the ends) and left normals."""
    tangent = np.empty_like(poly)
    tangent[1:-1] = (poly[2:] - poly[:-2]) / 2.0
    tangent[0] = poly[1] - poly[0]
    tangent[-1] = poly[-1] - poly[-2]
    tangent /= np.maximum(_norms(tangent), 1e-12)[:, None]
    normal = np.empty_like(tangent)
    normal[:, 0] = -tangent[:, 1]
    normal[:, 1] = tangent[:, 0]
    return tangent, normal


def _fill_gaps(values: Array, have: NDArray[np.bool_]) -> tuple[Array, int, int]:
    """Linear interpolation over empty bins between the first and last filled one."""
    idx = np.flatnonzero(have)
    if idx.size == 0:
        return values, 0, -1
    out = values.copy()
    k = np.arange(idx[0], idx[-1] + 1)
    out[k] = np.interp(k, idx, values[idx])
    return out, int(idx[0]), int(idx[-1])


# --- one strip -----------------------------------------------------------------------------


@dataclass(frozen=True)
class _Strip:
    centerline: Array
    width: float
    tips: tuple[bool, bool]  # whether each end was found on the outline (not guessed)
    stub: bool = False  # a short blob: its direction is not known


def _sides(ol: Outline) -> tuple[Array, Array, NDArray[np.bool_]]:
    """Split the outline at its farthest pair; both sides run from tip A to tip B.

    Returns the two sides and a per-outline-point side label (True: first side).
    """
    pts = ol.points
    n = len(pts)
    i, j, _ = farthest_pair(pts)
    if i > j:
        i, j = j, i
    first = pts[i : j + 1]
    second = np.concatenate([pts[j:], pts[: i + 1]])[::-1]
    label = np.zeros(n, bool)
    label[i : j + 1] = True
    return first, second, label


def _nearest_vertex(
    spine: Array, s_spine: Array, tangent: Array, pts: Array, station: Array, h: float
) -> NDArray[np.intp]:
    """Index of the spine vertex nearest to each point: what cKDTree(spine).query(pts)
    gives, found from a rough ``station`` per point at a fraction of a tree query's cost
    (~0.3 us a point here, most of a refinement round).

    One projection step onto the tangent at the guess puts each point near its foot; then
    each index moves to a neighbour while that neighbour is nearer (the exact test for two
    vertices: p is nearer v[k+1] than v[k] iff (p - v[k]).(v[k+1] - v[k]) > |v[k+1] - v[k]|^2
    / 2). Points still moving after a few steps (a fold, a far jump) get the tree's answer.
    The result is the nearest vertex along the point's own stretch of spine; it differs from
    the tree's only where another stretch comes nearer: 50 of 165,000 outline points on the
    path benchmark (its 100 synthetic paths unchanged; 3 of its 40 wrist paths move, by up to
    1.4 px, with the same error figures).
    """
    n = len(spine)
    last = n - 1
    k = np.clip(np.rint(station / h), 0, last).astype(np.intp)
    rel = pts - spine[k]
    s = s_spine[k] + rel[:, 0] * tangent[k, 0] + rel[:, 1] * tangent[k, 1]
    k = np.clip(np.rint(s / h), 0, last).astype(np.intp)
    seg = np.empty_like(spine)  # seg[i] = v[i + 1] - v[i]; the last one never used
    seg[:-1] = spine[1:] - spine[:-1]
    seg[-1] = 0.0
    half = (seg[:, 0] * seg[:, 0] + seg[:, 1] * seg[:, 1]) / 2
    todo = np.arange(len(pts))  # points that may still move (after the first pass: few)
    for _ in range(8):
        kt, p = k[todo], pts[todo]
        rel = p - spine[kt]
        km = np.maximum(kt - 1, 0)
        up = (kt < last) & (rel[:, 0] * seg[kt, 0] + rel[:, 1] * seg[kt, 1] > half[kt])
        down = (kt > 0) & (rel[:, 0] * seg[km, 0] + rel[:, 1] * seg[km, 1] < -half[km])
        moving = up | down
        if not moving.any():
            return k
        todo = todo[moving]
        k[todo] = (kt + up.astype(np.intp) - (down & ~up))[moving]
    k[todo] = cKDTree(spine).query(pts[todo])[1]
    return k


def _refine(
    spine: Array,
    ol: Outline,
    outline_tangent: Array,
    label: NDArray[np.bool_] | None,
    opts: PathOptions,
    width_hint: float,
    robust: bool = True,
    station: Array | None = None,
) -> tuple[Array, Array, Array, int]:
    """One round of cross-strip pairing.

    Returns the new centerline (stations lo..hi of ``spine`` moved along their normals), the
    per-station widths, each outline point's station along ``spine``, and lo.
    ``robust``: guard against bumps on one side (see _bump_robust_mid). On by default in every
    round: a spine pulled towards a bulge in an early round is not fully pulled back later.
    ``station``: rough stations of the outline points along ``spine`` (else a k-d tree).
    ``label``: each outline point's side; None: the side of ``spine`` it lies on (for the
    outlines of several pieces, which have no tips to split them at).
    """
    h = opts.spacing_px
    s_spine = arc_length(spine)
    tangent, normal = _frames(spine)
    if station is None:
        _, k = cKDTree(spine).query(ol.points)
    else:
        k = _nearest_vertex(spine, s_spine, tangent, ol.points, station, h)
    rel = ol.points - spine[k]
    s = s_spine[k] + np.einsum("ij,ij->i", rel, tangent[k])
    d = np.einsum("ij,ij->i", rel, normal[k])
    # Judge "along the strip" against the strip's course over about a width, not the local
    # tangent: near a square end the spine may still curl towards a corner, and the end's
    # edge would then look like a side and pull it further.
    sig = max(4.0, 0.7 * width_hint) / h
    course_t, _ = _frames(_smooth_xy(spine, sig))
    along = np.abs(np.einsum("ij,ij->i", outline_tangent, course_t[k])) > _COS_SIDE
    use = along & ~ol.on_border
    if label is None:  # several pieces' outlines: the side is the side of the spine
        label = d > 0
    n_st = len(spine)
    station = np.rint(s / h).astype(np.int64)
    inside = (station >= 0) & (station < n_st)
    # per station and side (side 0: the first), the mean offset: both sides in one bincount
    sel = use & inside
    bins = station[sel] + np.where(label[sel], 0, n_st)
    total = np.bincount(bins, weights=d[sel], minlength=2 * n_st).reshape(2, n_st)
    count = np.bincount(bins, minlength=2 * n_st).reshape(2, n_st)
    have = count > 0
    mean = np.divide(total, count, out=np.zeros((2, n_st)), where=have)
    offsets = []
    spans = []
    for side in (0, 1):
        filled, lo, hi = _fill_gaps(mean[side], have[side])
        offsets.append(filled)
        spans.append((lo, hi))
    lo = max(spans[0][0], spans[1][0])
    hi = min(spans[0][1], spans[1][1])
    if hi - lo < 2:
        raise NothingFoundError("mask: the seam blob has no two parallel sides (not a strip)")
    d1, d2 = offsets[0][lo : hi + 1], offsets[1][lo : hi + 1]
    width = np.abs(d1 - d2)
    # Judge bumps in a frame that cannot follow them: offsets from the spine smoothed over a
    # few strip widths (the spine itself may have been pulled towards a bump).
    w_med = _median(width)
    mid = (d1 + d2) / 2
    if robust:
        seg = spine[lo : hi + 1]
        ref = _smooth_xy(seg, max(20.0, 3.0 * w_med) / h)
        delta = np.einsum("ij,ij->i", seg - ref, normal[lo : hi + 1])
        mid = _bump_robust_mid(d1 + delta, d2 + delta, opts) - delta
    mid = gaussian_filter1d(mid, opts.offset_sigma_px / h, mode="nearest")
    new = spine[lo : hi + 1] + normal[lo : hi + 1] * mid[:, None]
    return new, width, s, lo


def _smooth_where(values: Array, weight: Array, sigma: float, den: Array | None = None) -> Array:
    """Gaussian smoothing of ``values`` using only stations of non-zero ``weight``
    (normalised convolution): it bridges the left-out stations from both sides.

    ``den``: the smoothed weight, when already computed for this weight and sigma."""
    if den is None:
        num, den = _smooth_rows(np.stack([weight * values, weight]), sigma, mode="constant")
        den = np.maximum(den, 1e-9)
    else:
        num = gaussian_filter1d(weight * values, sigma, mode="constant")
    out: Array = num / den
    return out


def _weight_norm(weight: Array, sigma: float) -> Array:
    """The denominator of _smooth_where (smoothed weight, kept off zero)."""
    out: Array = np.maximum(gaussian_filter1d(weight, sigma, mode="constant"), 1e-9)
    return out


def _width_excess(width: Array, sigma: float, tol: float) -> Array:
    """How far the width stands out above its robust trend at each station.

    The trend is a Gaussian smoothing that leaves out, round by round, the stations standing
    out by more than ``tol`` (bumps only ever add width, so they must not lift the trend).
    """
    n = len(width)
    keep = np.ones(n)
    trend = gaussian_filter1d(width, sigma)
    for _ in range(5):
        new_keep = (width - trend < tol).astype(np.float64)
        if np.array_equal(new_keep, keep):
            break  # settled: further rounds would repeat this one
        keep = new_keep
        trend = _smooth_where(width, keep, sigma)
    out: Array = width - trend
    return out


def _one_sided_runs(
    a1: Array, a2: Array, flag: NDArray[np.bool_], opts: PathOptions
) -> NDArray[np.bool_]:
    """Of the runs of ``flag``ged stations, those where one side alone stands out.

    ``a1``, ``a2``: the sides' outward offsets. Each side is compared with the straight
    bridge over the run from the unflagged stations; a run is one-sided when the calmer
    side's mean excess is under ``bump_one_sided`` of the other's.
    """
    n = len(flag)
    out = np.zeros(n, bool)
    if not flag.any() or flag.all():
        return out
    idx = np.arange(n)
    ci = np.flatnonzero(~flag)
    ex1 = a1 - np.interp(idx, ci, a1[ci])
    ex2 = a2 - np.interp(idx, ci, a2[ci])
    edges = np.flatnonzero(np.diff(np.concatenate([[0], flag.astype(np.int8), [0]])))
    i0, i1 = edges[::2], edges[1::2]
    # per-run means of both sides at once (one reduceat over the runs' starts and ends)
    sums = np.add.reduceat(np.stack([ex1, ex2]), edges[edges < n], axis=1)[:, ::2]
    means = sums / (i1 - i0)
    big, small = means.max(axis=0), means.min(axis=0)
    one_sided = (big > opts.bump_tol_px) & (small < opts.bump_one_sided * big)
    if one_sided.any():
        run_of = np.cumsum(np.diff(np.concatenate([[0], flag.astype(np.int8)])) > 0) - 1
        out = flag & one_sided[np.maximum(run_of, 0)]
    return out


def _bump_robust_mid(e1: Array, e2: Array, opts: PathOptions) -> Array:
    """Mid-points of the two sides' offsets (``e1``, ``e2`` per station), robust to bumps
    on one side (blobs of melt stuck to the strip, squeeze-out on one side).

    A bump of height b on one side widens the strip by b and moves the mid-point by b / 2;
    the strip widening alike on both sides (the squeeze-out fin at a corner, the melt's own
    width changes) moves it by nothing. So:

    1. Stations where the width stands out above its robust trend are candidates: at a short
       scale (``bump_sigmas_px[0]``: blobs a few pixels across) any excess, at the longer
       scales only runs where one side alone stands out (a long one-sided bulge; a long
       symmetric widening must not be touched).
    2. Over each candidate stretch each side gets a straight bridge from the calm stations
       on either side (a side's trend). A side may stand out beyond its bridge by at most
       what the other side does, plus ``bump_margin_px``: where both sides stand out alike
       nothing changes, a one-sided bump is cut back to the bridge.
    """
    n = len(e1)
    mid = (e1 + e2) / 2
    if n < 8:
        return mid
    h = opts.spacing_px
    sign = 1.0 if _median(e1 - e2) >= 0 else -1.0
    a1, a2 = sign * e1, -sign * e2  # outward offsets of the two sides
    width = a1 + a2
    tol = opts.bump_tol_px
    excess = np.full(n, -np.inf)
    for k, sig in enumerate(opts.bump_sigmas_px):
        ex = _width_excess(width, sig / h, tol)
        if k > 0:
            ex = np.where(_one_sided_runs(a1, a2, ex > tol, opts), ex, -np.inf)
        excess = np.maximum(excess, ex)
    calm = excess < tol
    ci = np.flatnonzero(calm)
    if ci.size < 2 or ci.size == n:
        return mid
    idx = np.arange(n)
    # each side's trend: its calm stations (lightly smoothed: pixel steps) bridged straight
    calm1, calm2 = _smooth_rows(np.stack([a1[ci], a2[ci]]), 1.5)
    t1 = np.interp(idx, ci, calm1)
    t2 = np.interp(idx, ci, calm2)
    b1, b2 = a1 - t1, a2 - t2
    c1 = np.minimum(b1, np.maximum(b2, 0.0) + opts.bump_margin_px)
    c2 = np.minimum(b2, np.maximum(b1, 0.0) + opts.bump_margin_px)
    fixed = sign * ((t1 + c1) - (t2 + c2)) / 2
    out: Array = np.where(calm, mid, fixed)
    return out


def _ray_hit(origin: Array, direction: Array, a: Array, e: Array, max_t: float) -> Array | None:
    """First point where a ray meets the closed polygon of edges ``a`` -> ``a + e``, within
    ``max_t``."""
    w0 = a[:, 0] - origin[0]
    w1 = a[:, 1] - origin[1]
    den = direction[0] * e[:, 1] - direction[1] * e[:, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (w0 * e[:, 1] - w1 * e[:, 0]) / den
        u = (w0 * direction[1] - w1 * direction[0]) / den
    ok = np.isfinite(t) & (t > 0) & (t <= max_t) & (u >= 0) & (u <= 1)
    if not np.any(ok):
        return None
    out: Array = origin + direction * float(np.min(t[ok]))
    return out


def _edges(outlines: list[Outline]) -> tuple[Array, Array]:
    """Start points and vectors of the closed outlines' edges a[i] -> a[i + 1]."""
    starts, vecs = [], []
    for ol in outlines:
        a = ol.points
        e = np.empty_like(a)  # closing back to a[0]
        e[:-1] = a[1:] - a[:-1]
        e[-1] = a[0] - a[-1]
        starts.append(a)
        vecs.append(e)
    if len(outlines) == 1:
        return starts[0], vecs[0]
    return np.concatenate(starts), np.concatenate(vecs)


def _extend_to_outline(
    line: Array, ol: Outline | list[Outline], width: float
) -> tuple[Array, tuple[bool, bool]]:
    """Extend both ends along their tangent to the outline (the strip's tip); ``ol`` may be
    the outlines of several pieces."""
    reach = max(3.0 * width, 12.0)
    look = min(len(line) - 1, 6)
    a, e = _edges(ol if isinstance(ol, list) else [ol])
    hits = []
    for end, prev in ((line[0], line[look]), (line[-1], line[-1 - look])):
        direction = end - prev
        direction /= max(float(np.hypot(direction[0], direction[1])), 1e-12)
        hits.append(_ray_hit(end, direction, a, e, reach))
    parts = []
    if hits[0] is not None:
        parts.append(hits[0][None])
    parts.append(line)
    if hits[1] is not None:
        parts.append(hits[1][None])
    return np.concatenate(parts), (hits[0] is not None, hits[1] is not None)


def _trim(line: Array, length: float) -> tuple[Array, int]:
    """Cut ``length`` off both ends of a line longer than 2.5 ``length``; also returns how
    many vertices went from the start."""
    s = arc_length(line)
    if s[-1] <= 2.5 * length:
        return line, 0
    keep = (s >= length) & (s <= s[-1] - length)
    out: Array = line[keep]
    return out, int(np.argmax(keep))


def _extend_straight(line: Array, length: float, spacing: float) -> Array:
    """Prolong both ends along their tangent by ``length``."""
    look = min(len(line) - 1, int(round(5.0 / spacing)) or 1)
    steps = np.arange(1, int(np.ceil(length / spacing)) + 1)[:, None] * spacing
    head_dir = line[0] - line[look]
    head_dir /= max(float(np.linalg.norm(head_dir)), 1e-12)
    tail_dir = line[-1] - line[-1 - look]
    tail_dir /= max(float(np.linalg.norm(tail_dir)), 1e-12)
    head = line[0] + steps[::-1] * head_dir
    tail = line[-1] + steps * tail_dir
    return np.concatenate([head, line, tail])


@dataclass(frozen=True)
class _FirstEstimate:
    """What the rough and the refined centerline of one outline share (computed once)."""

    spine: Array  # arc-length paired, smoothed, trimmed back by about a width
    width: float  # median distance between the paired sides
    label: NDArray[np.bool_]  # per outline point: on the first side
    outline_tangent: Array
    station: Array  # per outline point: its rough station along ``spine`` (warm start)


def _outline_tangent(pts: Array) -> Array:
    """Unit tangents of a closed outline (central differences)."""
    t = np.empty_like(pts)
    t[1:-1] = pts[2:] - pts[:-2]
    t[0] = pts[1] - pts[-1]
    t[-1] = pts[0] - pts[-2]
    out: Array = t / np.maximum(_norms(t), 1e-12)[:, None]
    return out


def _first_estimate(ol: Outline, opts: PathOptions) -> _FirstEstimate:
    h = opts.spacing_px
    first, second, label = _sides(ol)
    s1, s2 = arc_length(first), arc_length(second)
    # Each outline point's rough station: its side's arc-length share of the midline's length
    # (what the arc-length pairing below assumes). It only seeds _nearest_vertex.
    pts = ol.points
    n_pts = len(pts)
    i0 = int(np.argmax(label))
    frac = np.empty(n_pts)
    frac[i0 : i0 + len(first)] = s1 / max(s1[-1], 1e-12)
    back = (i0 - np.arange(len(second))) % n_pts  # outline index of each point of ``second``
    frac[back[1:-1]] = (s2 / max(s2[-1], 1e-12))[1:-1]
    count = max(8, int(round(max(s1[-1], s2[-1]) / h)))
    a, b = resample(first, count=count, s=s1), resample(second, count=count, s=s2)
    mid = (a + b) / 2
    s_mid = arc_length(mid)
    spine = resample(mid, h, s=s_mid)
    if len(spine) < 4:
        raise NothingFoundError("mask: the seam blob is too short to have a centerline")
    spine = _smooth_xy(spine, 3.0 / h)
    outline_tangent = _outline_tangent(pts)
    # The first spine is poor near the ends (there one side takes in the end cap): cut it
    # back by about a width, and let each round extend it straight again so that the cross-
    # strip pairing decides how far the two sides run parallel.
    w_est = max(_median(_norms(a - b)), 3.0)
    trimmed, cut = _trim(spine, w_est)
    station = frac * s_mid[-1] - cut * h
    return _FirstEstimate(trimmed, w_est, label, outline_tangent, station)


def strip_centerline(
    ol: Outline, opts: PathOptions, rough: bool = False, first: _FirstEstimate | None = None
) -> _Strip:
    """Centerline of one strip-shaped outline, tip to tip.

    ``rough``: stop after the first (arc-length paired) estimate, which is enough to decide
    how the pieces of a broken seam join up. ``first``: that estimate, when already made.
    """
    h = opts.spacing_px
    est = first if first is not None else _first_estimate(ol, opts)
    spine = est.spine
    if rough:
        line, tips = _extend_to_outline(spine, ol, est.width)
        return _Strip(centerline=resample(line, h), width=est.width, tips=tips)
    med_width = est.width
    station = est.station  # of the outline points along ``spine``
    for _ in range(opts.iterations):
        grown = _extend_straight(resample(spine, h), 1.5 * med_width + 2.0, h)
        head = int(np.ceil((1.5 * med_width + 2.0) / h)) * h  # the extension before it
        spine, width, s, lo = _refine(
            grown, ol, est.outline_tangent, est.label, opts, med_width, station=station + head
        )
        station = s - lo * h
        med_width = _median(width)
    line, tips = _extend_to_outline(spine, ol, med_width)
    return _Strip(centerline=resample(line, h), width=med_width, tips=tips)


# --- several pieces ------------------------------------------------------------------------


def _rough_piece(ol: Outline, comp: Component, opts: PathOptions) -> _Strip:
    """A rough centerline of a candidate piece; a short blob gets its long axis."""
    if comp.blob.elongation >= opts.min_elongation and comp.blob.length_px >= opts.min_length_px:
        return strip_centerline(ol, opts, rough=True)
    i, j, d = farthest_pair(ol.points)
    if d < 2.0:
        raise NothingFoundError("mask: blob too small to be a piece of the seam")
    axis = np.array([ol.points[i], ol.points[j]])
    return _Strip(
        centerline=resample(axis, opts.spacing_px), width=comp.blob.width_px, tips=(True, True)
    )


def _point_back(line: Array, dist: float, from_end: bool) -> tuple[Array, int]:
    """The point ``dist`` along the line from one end, and its index."""
    s = arc_length(line)
    if from_end:
        i = int(np.searchsorted(s, s[-1] - dist))
        i = min(max(i, 0), len(line) - 1)
    else:
        i = int(np.searchsorted(s, dist))
        i = min(i, len(line) - 1)
    return line[i], i


def _join(pieces: list[_Strip], opts: PathOptions) -> tuple[Array, int, list[tuple[Array, Array]]]:
    """Join the first (main) piece with pieces that continue it across short breaks.

    Ends are judged a width back from the tip: at a break the last pixels of a centerline
    hook (the break's edge is rarely square to the strip), and a short piece's sides are
    poorly defined. A piece continues the line when its near end is within ``join_gap_px``
    of an end of the line and its middle lies ahead of that end, within ``join_angle_deg``
    of the line's direction there. Returns the joined line, the piece count, and the bridges
    (pairs of points a width inside the pieces on either side of each gap).
    """
    w = max(pieces[0].width, 4.0)
    line = pieces[0].centerline
    rest = list(pieces[1:])
    bridges: list[tuple[Array, Array]] = []
    cos_max = float(np.cos(np.deg2rad(opts.join_angle_deg)))
    while rest:
        best: tuple[float, int, Array, tuple[Array, Array]] | None = None
        for idx, other in enumerate(rest):
            middle = other.centerline[len(other.centerline) // 2]
            for at_end in (False, True):
                anchor, ia = _point_back(line, w, at_end)
                back, _ = _point_back(line, 3 * w, at_end)
                out_dir = anchor - back
                out_dir /= max(float(np.linalg.norm(out_dir)), 1e-12)
                tip = line[-1] if at_end else line[0]
                cand = other.centerline
                if np.linalg.norm(cand[-1] - tip) < np.linalg.norm(cand[0] - tip):
                    cand = cand[::-1]
                dist = float(np.linalg.norm(cand[0] - tip))
                ahead = middle - anchor
                reach = float(np.linalg.norm(ahead))
                if reach < 1e-9 or float(np.dot(ahead / reach, out_dir)) < cos_max:
                    continue
                if dist > (opts.join_gap_px if other.stub else opts.join_long_gap_px):
                    continue
                if dist > opts.join_gap_px:
                    # a long gap: the piece itself must run along the line, and start near
                    # the line's extension (not just lie somewhere ahead)
                    own = cand[-1] - cand[0]
                    own /= max(float(np.linalg.norm(own)), 1e-12)
                    gap = cand[0] - anchor
                    lateral = abs(float(gap[0] * out_dir[1] - gap[1] * out_dir[0]))
                    if float(np.dot(own, out_dir)) < cos_max or lateral > max(2 * w, 0.15 * dist):
                        continue
                if best is None or dist < best[0]:
                    c_anchor, ic = _point_back(cand, min(w, arc_length(cand)[-1] / 3), False)
                    if at_end:
                        merged = np.concatenate([line[: ia + 1], cand[ic:]])
                    else:
                        merged = np.concatenate([cand[ic:][::-1], line[ia:]])
                    best = (dist, idx, merged, (anchor, c_anchor))
        if best is None:
            break
        line = best[2]
        rest.pop(best[1])
        bridges.append(best[3])
    return resample(line, opts.spacing_px), 1 + len(bridges), bridges


def centerline_from_mask(
    mask: ArrayLike, *, source: str = "mask", options: PathOptions | None = None
) -> SeamPath:
    """The seam's ordered centerline in a binary mask (non-zero = seam).

    Raises InputError for a mask that is not binary (or has one level only) and
    NothingFoundError when no blob is large and elongated enough to be a seam. The path runs
    from the end nearer the top of the image (smaller v) to the other.
    """
    start = time.perf_counter()
    opts = options or PathOptions()
    binary, box = seam_image(np.asarray(mask), source)
    size = (binary.shape[1], binary.shape[0])
    found = components(binary, box=box)
    ignored: list[dict[str, Any]] = []
    seams: list[Component] = []  # elongated: can be the seam
    stubs: list[Component] = []  # sizable but short: can only be a piece of a broken seam
    for comp in found:
        b = comp.blob
        if b.area_px < opts.min_area_px:
            ignored.append(b.summary("too small"))
        elif b.length_px < opts.min_length_px or b.elongation < opts.min_elongation:
            stubs.append(comp)
        else:
            seams.append(comp)
    if not seams:
        largest = max((c.blob for c in found), key=lambda b: b.area_px)
        raise NothingFoundError(
            f"{source}: no seam: the largest blob is {largest.area_px} px, "
            f"{largest.length_px:.0f} px long, elongation {largest.elongation:.1f} (a seam "
            f"needs >= {opts.min_area_px} px, >= {opts.min_length_px:.0f} px long, "
            f"elongation >= {opts.min_elongation})"
        )
    seams.sort(key=lambda c: c.blob.area_px, reverse=True)
    main_comp = seams[0]
    others = sorted(seams[1:] + stubs, key=lambda c: c.blob.area_px, reverse=True)
    joined = [main_comp]
    bridged = None
    fast = None
    if opts.fast:
        rules = JoinRules(
            gap_px=opts.join_gap_px,
            long_gap_px=opts.join_long_gap_px,
            angle_deg=opts.join_angle_deg,
            min_elongation=opts.min_elongation,
            min_length_px=opts.min_length_px,
        )
        res = fast_seam_centerline(main_comp, others, size, opts.spacing_px, rules)
        # joined pieces whose line crosses itself: side by side, not one strip (the outline
        # method then decides)
        if res is not None and (len(res.joined) == 1 or _is_simple(res.centerline_px)):
            fast = res.centerline_px, res.width_px
            joined = res.joined
            ignored.extend(c.blob.summary(reason) for c, reason in res.not_joined)
    main_outline = None
    if fast is None:
        main_outline = outline(main_comp.crop, main_comp.origin, size, opts.outline_sigma_px)
    main_first: _FirstEstimate | None = None
    if others and main_outline is not None and fast is None:
        # Several blobs: a broken seam, or a seam and clutter. Decide on rough centerlines
        # which continue the largest; measure the result once, bridged.
        main_first = _first_estimate(main_outline, opts)
        strips = [strip_centerline(main_outline, opts, rough=True, first=main_first)]
        used = [main_comp]
        outlines = {id(main_comp): main_outline}
        for comp in others:
            ol = outline(comp.crop, comp.origin, size, opts.outline_sigma_px)
            try:
                strips.append(_rough_piece(ol, comp, opts))
            except NothingFoundError:
                ignored.append(comp.blob.summary("not a strip"))
                continue
            used.append(comp)
            outlines[id(comp)] = ol
        rough_line, _, _ = _join(strips, opts)
        widths = [strips[0].width]
        rough_tree = cKDTree(rough_line)  # one tree for all the pieces' checks
        for comp, st in zip(used[1:], strips[1:], strict=True):
            probe = st.centerline[:: max(1, len(st.centerline) // 8)]
            if float(np.min(rough_tree.query(probe)[0])) > 1.0:
                stub = comp.blob.elongation < opts.min_elongation
                reason = "not elongated" if stub else "another elongated blob, not in line"
                ignored.append(comp.blob.summary(reason))
            else:
                joined.append(comp)
                widths.append(st.width)
        if len(joined) > 1:
            bridged = _joined_centerline(
                [outlines[id(c)] for c in joined], rough_line, _median(widths), opts
            )
            if bridged is not None and not _is_simple(bridged[0]):
                # pieces side by side (the two edges left of a partly cleaned stretch) make
                # a joined line that folds back: not one strip
                bridged = None
            if bridged is None:  # the bridges did not make one strip: the main piece alone
                for comp in joined[1:]:
                    ignored.append(comp.blob.summary("in line with the seam, but not joined"))
                joined = [main_comp]
    if fast is not None:
        line, width = fast
    elif bridged is None:
        assert main_outline is not None
        main = strip_centerline(main_outline, opts, first=main_first)
        line, width = main.centerline, main.width
    else:
        line, width = bridged
    pieces = len(joined)
    holes_total = sum(c.holes for c in joined)
    if line[0, 1] > line[-1, 1] or (line[0, 1] == line[-1, 1] and line[0, 0] > line[-1, 0]):
        line = line[::-1].copy()
    length = float(arc_length(line)[-1])
    if length < opts.min_length_px:
        raise NothingFoundError(f"{source}: no seam: the centerline is only {length:.1f} px long")
    if not _is_simple(line):
        raise InputError(f"{source}: expected one seam strip, got a blob whose centerline crosses")
    touches = any(c.blob.touches_border for c in joined)
    return SeamPath(
        centerline_px=line,
        length_px=length,
        width_px=width,
        touches_border=bool(touches),
        holes_filled=holes_total,
        pieces=pieces,
        blobs_ignored=ignored,
        ms=(time.perf_counter() - start) * 1e3,
    )


def _hermite_gaps(line: Array, covered: NDArray[np.bool_], margin: int) -> Array:
    """Replace each interior run of uncovered stations (a break: no outline on either side)
    and ``margin`` stations on either side of it by a cubic Hermite curve between the run's
    ends, with the pieces' own end directions: a smooth join, not a straight bridge with
    kinks where the pieces' centerlines hook into the gap."""
    n = len(line)
    idx = np.flatnonzero(covered)
    if idx.size < 2:
        return line
    out = line.copy()
    # runs of a few stations are the spread of points round a bend, not a break
    gaps = np.flatnonzero(np.diff(idx) > 3)
    look = max(3, margin)
    for g in gaps:
        a = max(int(idx[g]) - margin, 0)
        b = min(int(idx[g + 1]) + margin, n - 1)
        if a < 1 or b > n - 2:
            continue
        p0, p1 = line[a], line[b]
        t0 = line[a] - line[max(a - look, 0)]
        t1 = line[min(b + look, n - 1)] - line[b]
        chord = float(np.hypot(*(p1 - p0)))
        t0 *= chord / max(float(np.hypot(*t0)), 1e-12)
        t1 *= chord / max(float(np.hypot(*t1)), 1e-12)
        u = np.linspace(0.0, 1.0, b - a + 1)[:, None]
        h00, h10 = 2 * u**3 - 3 * u**2 + 1, u**3 - 2 * u**2 + u
        h01, h11 = -2 * u**3 + 3 * u**2, u**3 - u**2
        out[a : b + 1] = h00 * p0 + h10 * t0 + h01 * p1 + h11 * t1
    return out


def _joined_centerline(
    outlines: list[Outline], rough: Array, width: float, opts: PathOptions
) -> tuple[Array, float] | None:
    """Centerline of a broken seam: all its pieces' outlines refined as one strip.

    The rough joined line (pieces' rough centerlines, straight across the gaps) is the first
    spine; every round pairs the outline points of all pieces across it (the side of a point
    is the side of the spine it lies on), so near a break each piece's sides still count up
    to where they end, and inside the gap the offsets are interpolated between the pieces.
    The gaps themselves are then closed by a smooth curve (``_hermite_gaps``) that continues
    the pieces' own directions.
    """
    h = opts.spacing_px
    pts = np.concatenate([ol.points for ol in outlines])
    union = Outline(points=pts, on_border=np.concatenate([ol.on_border for ol in outlines]))
    tangent = np.concatenate([_outline_tangent(ol.points) for ol in outlines])
    spine, _ = _trim(resample(rough, h), width)
    med_width = width
    s = lo = None
    try:
        for _ in range(opts.iterations):
            grown = _extend_straight(resample(spine, h), 1.5 * med_width + 2.0, h)
            spine, w, s, lo = _refine(grown, union, tangent, None, opts, med_width)
            med_width = _median(w)
    except NothingFoundError:
        return None
    # stations of the final spine that an outline point (on a side) lies near
    station = np.rint(s / h).astype(np.int64) - lo
    n_st = len(spine)
    ok = (station >= 0) & (station < n_st)
    covered = np.zeros(n_st, bool)
    covered[station[ok]] = True
    spine = _hermite_gaps(spine, covered, int(np.ceil(0.5 * med_width / h)))
    line, _ = _extend_to_outline(spine, outlines, med_width)
    return resample(line, h), med_width


def _is_simple(line: Array) -> bool:
    """Whether the polyline does not cross itself. A line whose projection on its chord
    only increases cannot (the usual case, a few microseconds); else shapely decides."""
    chord = line[-1] - line[0]
    proj = line @ chord
    if bool((proj[1:] > proj[:-1]).all()):
        return True
    return bool(LineString(line).is_simple)


def centerline_to_base(
    centerline_px: ArrayLike,
    camera: Any,
    base_from_flange: ArrayLike,
    plane_z: float,
) -> Array:
    """Pixels of the wrist camera's image onto the plane z = ``plane_z`` in the base frame.

    ``camera`` is a calibration.camera.CameraModel with ``flange_from_camera`` set (the
    hand-eye result); ``base_from_flange`` the flange pose when the image was taken. Pixels
    are the distorted (as recorded) image's: the camera model undistorts them. Returns (N, 3).
    """
    from calibration.camera import back_project_to_plane

    uv = np.asarray(centerline_px, dtype=np.float64).reshape(-1, 2)
    if camera.flange_from_camera is None:
        raise InputError(f"camera '{camera.name}': expected flange_from_camera (a wrist camera)")
    T = np.asarray(base_from_flange, dtype=np.float64)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise InputError(f"base_from_flange: expected a finite 4x4 transform, got {T.shape}")
    world_from_camera = T @ camera.flange_from_camera
    out: Array = back_project_to_plane(camera, uv, world_from_camera, plane_z)
    return out


def _warm_up() -> None:
    """Run the path on three synthetic strips at import (a few ms, once per process).

    The first call of each OpenCV function in a process pays its one-time set-up (CPU
    dispatch, buffers), and the first large arrays cost page faults (glibc maps them fresh
    until its allocation threshold has grown). ``seampath path`` extracts one mask per
    process, so without this its JSON ``ms`` carried that set-up, which is not work on the
    mask. The strips are on a frame of the camera's (640 x 480): one across the whole frame,
    wide (the largest crops: glibc then serves crops of that size from its heap, already
    mapped, instead of mapping them afresh), one broken in two (the pieces' path), one of a
    usual size. ``seampath path`` on 24 wrist and alt masks, one process each: median /
    90th percentile / max 1.03 / 1.49 / 1.62 ms with these three, 1.17 / 1.90 / 2.27 ms
    with the usual strip alone (0.95 ms median in a warm process)."""
    whole = np.zeros((480, 640), np.uint8)
    cv2.line(whole, (2, 2), (637, 477), 255, 24)
    usual = np.zeros((480, 640), np.uint8)
    cv2.line(usual, (150, 100), (450, 350), 255, 13)
    broken = usual.copy()
    cv2.line(broken, (290, 217), (310, 233), 0, 26)
    for mask in (whole, broken, usual):
        centerline_from_mask(mask, source="warm-up")  # plain seams: it raises only on a bug


_warm_up()
