"""A one-strip seam centerline by vectorised normal profiles: the fast path of seam_path.

``seam_path.strip_centerline`` pairs the outline's points across the strip, one refinement
round after another, with a robust width trend per round: accurate, but ~2,300 numpy calls a
mask. This module reaches the same centre with a fixed, small number of whole-array steps
(about 150 numpy/OpenCV calls, none per station), on the blob's bounding-box crop:

1. Ends: the farthest pair of the blob's pixels (convex hull, ``seam_ends.farthest_pair``)
   gives the strip's axis.
2. Coarse centerline: the pixels projected on that axis, binned every ``bin_px``; per bin the
   median of the across-axis coordinate (robust to blobs stuck on one side), from one sort.
   A bin whose pixels fall into two runs across the axis means the strip folds back over
   the axis (a U or a hook): the projection cannot describe it, and ``None`` is returned so
   that the caller uses the outline method.
3. Refinement, twice: stations every ``station_px`` along the current curve, unit normals
   from its smoothed tangent; the lightly blurred mask sampled along every normal at
   ``step_px`` by ONE ``cv2.remap``; per row the first 0.5 crossing outwards on each side
   from the centre, interpolated linearly (one argmax over a boolean array, no loop per
   station). The centre is the midpoint of the two edges, except
   - where the width stands out above its running median (``scipy.ndimage.median_filter``)
     and the midpoint has moved off its own running median (one side alone widens: a blob
     of melt stuck to the strip): the centre is taken from the calmer edge, half the width
     trend in;
   - where one edge is no edge (the image border cuts the strip there, or no crossing within
     reach): likewise from the other edge;
   - where both sides widen alike (squeeze-out fin at a corner) the midpoint stands.
   Stations whose centre is not well on the mask (a break in the strip, its edge, a curl
   the coarse curve cut across) are dropped and their offsets interpolated from their
   neighbours. The offsets are smoothed by a Gaussian over arc length and the stations
   moved by them.
4. Tips: a little inside each end (past the end cap, which the profiles see instead of the
   sides), along the curve's direction over the last two widths, to the 0.5 crossing. The
   coarse curve's ends are cut likewise before the first round: its last bins hold only a
   corner of a slanted or forked end cap.

Why not the outline: the outline (marching squares over the blurred mask) samples the same
field along the *outline's* normals and then has to pair points of the two sides, which is
where the per-station Python work went; sampling along the *centerline's* normals gives each
station both edges at once.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np
from numpy.typing import NDArray

from app.vision.seam_contour import Component
from app.vision.seam_ends import farthest_pair
from app.vision.smoothing import gaussian_kernel

Array = NDArray[np.float64]
CArray = NDArray[np.complex128]  # points as u + i v: one numpy call moves both coordinates


@dataclass(frozen=True)
class FastOptions:
    """Tuning of the profile method (pixels unless named otherwise)."""

    blur_sigma_px: float = 0.7  # the outline's light smoothing (rounds the staircase)
    bin_px: float = 4.0  # coarse centerline: bin length along the end-to-end axis
    fold_gap_px: float = 2.5  # a gap this wide across one bin: the strip folds back ...
    fold_share: float = 0.25  # ... when the smaller run holds this share of a bin's pixels
    station_px: float = 2.0  # refinement stations along the curve
    step_px: float = 0.5  # sample step along each normal (0.25: the same figures)
    rounds: int = 2  # refinement rounds (each with new normals from the refined curve)
    tangent_sigma_px: float = 3.0  # smoothing of the curve before taking its tangent
    offset_sigma_px: float = 3.0  # Gaussian smoothing of the centre offsets along the curve
    end_trim: float = 0.6  # widths cut off the ends before they are prolonged again
    end_look_widths: float = 2.0  # direction out of an end: chord over this many widths
    coarse_trim: float = 1.0  # widths cut off the coarse curve's ends before round 0
    min_centre_field: float = 0.9  # a station on less of the blurred mask is dropped
    reach: float = 1.0  # profiles reach this many widths (and the margin) to each side
    reach_margin_px: float = 3.0
    trend_px: float = 40.0  # running-median window of the width and of the midpoint
    trend_stride: int = 6  # the running median is taken every this many stations
    bump_tol_px: float = 0.7  # width excess over its trend that counts as a bump
    bump_margin_px: float = 0.5  # in a bump, one edge may stand out this much more
    min_width_share: float = 0.5  # narrower than this share of the trend: a thread, dropped
    min_good_share: float = 0.5  # fewer stations with both edges: hand back (None)
    break_margin_widths: float = 0.5  # joined pieces: stations this near a break are bridged


_DEFAULTS = FastOptions()


def _filter(z: NDArray[np.generic], k: NDArray[np.float32]) -> NDArray[np.generic]:
    """Correlation of a 1-D real or complex signal with the odd-length kernel ``k`` (1, K),
    ends repeated: one cv2.filter2D over the samples as a one-row float32 image (complex:
    two channels). In single precision (1e-4 px on image coordinates, far below what the
    smoothing is for) OpenCV's vector path takes a third of the time of numpy's
    pad-and-convolve, and of its own float64 path. Returns float32 / complex64."""
    single = np.complex64 if z.dtype.kind == "c" else np.float32
    a = z.astype(single)
    src = a.view(np.float32).reshape(1, len(a), -1)
    out = cv2.filter2D(src, -1, k, borderType=cv2.BORDER_REPLICATE)
    res: NDArray[np.generic] = out.reshape(-1).view(single)
    return res


@lru_cache(maxsize=64)
def _kernel(sigma: float) -> NDArray[np.float32]:
    """``gaussian_kernel(sigma)`` as a float32 row, for ``_filter``."""
    out: NDArray[np.float32] = gaussian_kernel(sigma).astype(np.float32).reshape(1, -1)
    return out


def _smooth(z: NDArray[np.generic], sigma: float) -> NDArray[np.generic]:
    """Gaussian smoothing of a 1-D real or complex signal, ends repeated (scipy's
    gaussian_filter1d, mode "nearest", truncate 4), in single precision."""
    return _filter(z, _kernel(round(float(sigma), 3)))


@lru_cache(maxsize=16)
def _derivative_kernel(sigma: float) -> NDArray[np.float32]:
    """The Gaussian of ``sigma`` samples combined with the central difference z[i+1] - z[i-1]:
    one filter gives the smoothed curve's tangent."""
    k = gaussian_kernel(sigma)
    pad = np.zeros(2)
    out: NDArray[np.float32] = (
        (np.concatenate((pad, k)) - np.concatenate((k, pad))).astype(np.float32).reshape(1, -1)
    )
    return out


def _resample(z: CArray, spacing: float) -> CArray:
    """Uniform arc-length resampling of a polyline, ends kept."""
    s = np.empty(len(z))
    s[0] = 0.0
    np.cumsum(np.abs(z[1:] - z[:-1]), out=s[1:])
    n = max(2, int(s[-1] / spacing + 0.5) + 1)
    out: CArray = np.interp(np.arange(n) * (s[-1] / (n - 1)), s, z)
    return out


def _unit_tangent(z: CArray, sigma: float) -> CArray:
    """Unit tangents (central differences) of the polyline smoothed over ``sigma`` samples
    (at the ends: the difference of the smoothed curve with its end repeated)."""
    if sigma > 0:
        t: CArray = _filter(z, _derivative_kernel(round(float(sigma), 3)))
    else:
        t = np.empty_like(z)
        t[1:-1] = z[2:] - z[:-2]
        t[0] = z[1] - z[0]
        t[-1] = z[-1] - z[-2]
    out: CArray = t / np.maximum(np.abs(t), 1e-12)
    return out


def _median(values: Array) -> float:
    a = np.sort(values)
    n = len(a)
    return float(a[n // 2]) if n % 2 else float(0.5 * (a[n // 2 - 1] + a[n // 2]))


def _field(
    crop: NDArray[np.uint8], origin: tuple[int, int], size: tuple[int, int], sigma: float
) -> NDArray[np.float32]:
    """The blob's crop as float32, blurred; outside the image it is 0. As for the outline:
    the image edge is replicated for the blur, so a cut strip runs on straight to the edge,
    and the 0.5 crossing lies on the edge itself."""
    x0, y0 = origin
    w_img, h_img = size
    sx0, sy0 = max(x0, 0), max(y0, 0)
    sx1, sy1 = min(x0 + crop.shape[1], w_img), min(y0 + crop.shape[0], h_img)
    sub = crop[sy0 - y0 : sy1 - y0, sx0 - x0 : sx1 - x0]
    if sigma > 0:
        # cv2.GaussianBlur's kernel (+-4 sigma) in one separable pass from the 0/1 bytes
        # straight to float32: half the cost of converting first and blurring the floats
        k = gaussian_kernel(round(float(sigma), 3))
        sub = cv2.sepFilter2D(sub, cv2.CV_32F, k, k, borderType=cv2.BORDER_REPLICATE)
    else:
        sub = sub.astype(np.float32)
    if sub.shape == crop.shape:
        out: NDArray[np.float32] = sub
        return out
    field = np.zeros(crop.shape, np.float32)
    field[sy0 - y0 : sy1 - y0, sx0 - x0 : sx1 - x0] = sub
    return field


def _ends(pix: Array, hull: NDArray[np.int32] | None = None) -> tuple[complex, complex, float]:
    """The farthest pair of a pixel set (row by row, as cv2.findNonZero gives them) as
    complex points, and their distance. It is a pair of the hull's vertices (``hull``, in
    the pixels' coordinates, when the caller has it: a component's, from its border), and
    the hull of a pixel set is the hull of each row's two extremes: a few hundred points,
    not thousands. A strip's hull has a few dozen vertices: all their pairs are compared at
    once (seam_ends.farthest_pair's calipers for a large hull)."""
    if hull is None:
        ys = pix[:, 1]
        first = np.flatnonzero(ys[1:] != ys[:-1]) + 1
        ext = pix[np.concatenate(([0], first - 1, first, [len(pix) - 1]))]
        # integer pixel centres: OpenCV's integer hull, exact and cheaper than its float one
        hf = cv2.convexHull(ext.astype(np.int32)).reshape(-1, 2).astype(np.float64)
    else:
        hf = hull.astype(np.float64)
    if len(hf) > 256:
        i, j, dist = farthest_pair(hf)
    else:
        x, y = hf[:, 0], hf[:, 1]
        dx, dy = x[:, None] - x, y[:, None] - y
        d2 = dx * dx + dy * dy  # squared: no square root (hypot) per pair
        k = int(d2.argmax())
        i, j = divmod(k, len(hf))
        dist = float(np.sqrt(d2.flat[k]))
    return complex(*hf[i]), complex(*hf[j]), dist


def _coarse(
    pix: Array, o: FastOptions, pieces: bool = False, hull: NDArray[np.int32] | None = None
) -> tuple[CArray, float] | None:
    """Per-bin median across the end-to-end axis; None when the strip folds back over it.

    ``pix``: the blob's pixel centres (N, 2), row by row, as cv2.findNonZero gives them.
    Returns the coarse curve (complex, crop coordinates) and the bins' median extent across
    the axis (the strip's width over the cosine of its angle to the axis, plus a pixel).
    ``pieces``: the pixels of several pieces in line; bins in their gaps are interpolated."""
    a, far, dist = _ends(pix, hull)
    if dist < 2 * o.bin_px:
        return None
    z = pix.view(np.complex128).ravel()
    u = (far - a) / dist
    w = (z - a) * u.conjugate()  # real: along the axis, imag: across it
    n_bins = int(dist // o.bin_px) + 1
    b = (w.real * (1.0 / o.bin_px)).astype(np.int32)  # >= 0: a is an end of the farthest pair
    np.minimum(b, n_bins - 1, out=b)
    # one sort orders the pixels by bin, then across: key = bin * big + across in 1/8 px
    low = w.imag.min()
    q = ((w.imag - low) * 8.0).astype(np.int32)
    big = int(q.max()) + 1
    key = b * np.int32(big) + q  # int32: a bin count times 8 extents is far below 2**31
    key.sort()
    counts = np.bincount(b, minlength=n_bins)
    have = counts > 0
    if not pieces and not have.all():  # a connected blob covers every bin
        return None
    ends = counts.cumsum()
    starts = ends - counts
    gaps = key[1:] - key[:-1]
    gaps[ends[:-1] - 1] = 0  # steps from one bin to the next are not gaps
    gi = np.flatnonzero(gaps > 8.0 * o.fold_gap_px)
    if len(gi):
        # Two runs across one bin: the strip comes back over the axis, unless the smaller
        # run is only a speck joined to the strip at a corner pixel.
        bi = key[gi] // big
        smaller = np.minimum(gi + 1 - starts[bi], ends[bi] - gi - 1)
        if bool((smaller > o.fold_share * _median(counts[have].astype(np.float64))).any()):
            return None
    along = (np.arange(n_bins) + 0.5) * o.bin_px
    along[-1] = 0.5 * ((n_bins - 1) * o.bin_px + dist)  # the last bin is shorter
    if not have.all():  # gaps between pieces: straight across (the refinement bridges them)
        hv = np.flatnonzero(have)
        starts, ends, counts, along_h = starts[hv], ends[hv], counts[hv], along[hv]
        base = hv * big
    else:
        along_h = along
        base = np.arange(n_bins) * big
    med = ((key[starts + (counts - 1) // 2] + key[starts + counts // 2]) * 0.5 - base + 0.5) / 8
    extent = (key[ends - 1] - key[starts]) / 8.0 + 1.0
    if len(along_h) < n_bins:
        med = np.interp(along, along_h, med)
    curve: CArray = a + (along + 1j * (med + low)) * u
    return curve, _median(extent)


def _sample(
    field: NDArray[np.float32], z: CArray, direction: CArray, steps: NDArray[np.float32]
) -> NDArray[np.float32]:
    """The field at ``z[i] + direction[i] * steps[j]`` (bilinear, 0 outside): one remap for
    all rows. The positions are built as complex64, which are the (x, y) float32 pairs of
    remap's one-map form: one broadcast for both coordinates."""
    grid = z.astype(np.complex64)[:, None] + direction.astype(np.complex64)[:, None] * steps
    xy = grid.view(np.float32).reshape(grid.shape[0], grid.shape[1], 2)
    out: NDArray[np.float32] = cv2.remap(
        field, xy, None, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT
    )
    return out


def _crossings(f: NDArray[np.float32], step: float) -> Array:
    """Per row of samples running outwards from column 0 (on the mask): the distance to the
    first 0.5 crossing, interpolated linearly between the samples either side; NaN where
    there is none (or column 0 is off the mask)."""
    rows, cols = f.shape
    j = (f < 0.5).argmax(axis=1)  # first sample off the mask (0: none, or off at the start)
    jm = np.maximum(j, 1)
    jj = jm + np.arange(0, rows * cols, cols)
    flat = f.ravel()
    f0 = flat[jj - 1]
    d: Array = (jm + ((f0 - 0.5) / np.maximum(f0 - flat[jj], 1e-6) - 1.0)) * step
    d[j == 0] = np.nan
    return d


def _steps(m: int, o: FastOptions) -> NDArray[np.float32]:
    """Sample offsets 0, step, ..., m steps along a profile."""
    out: NDArray[np.float32] = np.arange(m + 1, dtype=np.float32) * np.float32(o.step_px)
    return out


def _trim(z: CArray, count: float) -> CArray:
    """``count`` samples off both ends of a polyline that has at least four times as many."""
    k = int(count)
    out: CArray = z[k : len(z) - k] if len(z) > 4 * k else z
    return out


def _ends_dir(z: CArray, look: int) -> CArray:
    """Unit directions out of both ends of a polyline, over ``look`` samples."""
    k = min(look, len(z) - 1)
    d = np.array([z[0] - z[k], z[-1] - z[-1 - k]])
    out: CArray = d / np.maximum(np.abs(d), 1e-12)
    return out


def _look(width: float, spacing: float, o: FastOptions) -> int:
    """Samples ``spacing`` apart over which the direction out of an end is taken."""
    return max(1, int(round(max(6.0, o.end_look_widths * width) / spacing)))


def _running_median(
    vals: Array, good: NDArray[np.intp], n: int, window: float, stride: int
) -> Array:
    """Running medians of the rows of ``vals`` (k, n) over ``window`` of the stations
    ``good``, taken every ``stride`` of them and interpolated to all ``n`` stations."""
    ng = len(good)
    win = min(max(3, int(window) | 1), ng - 1 + ng % 2)
    starts = np.arange(0, ng - win + stride, stride)  # the last window ends at the last
    starts[-1] = ng - win
    windows = vals[:, good[starts[:, None] + np.arange(win)]]
    med = np.partition(windows, win // 2, axis=-1)[..., win // 2]
    at = good[starts + win // 2].astype(np.float64)
    idx = np.arange(n, dtype=np.float64)
    out = np.empty((len(med), n))
    for row, m in zip(out, med, strict=True):
        row[:] = np.interp(idx, at, m)
    return out


def _refine(
    curve: CArray,
    field: NDArray[np.float32],
    reach: float,
    o: FastOptions,
    bounds: tuple[float, float, float, float] | None,
    pieces: bool = False,
) -> tuple[CArray, Array] | None:
    """One round: stations along ``curve`` moved to the middle of the strip.

    ``pieces``: the curve runs over several pieces in line; every break between them is
    bridged by a Hermite curve from a margin of stations back (see ``_hermite_gaps``).

    Returns the new stations (those off the mask past either end left out) and the widths
    where both edges were found; None when too few stations have both edges."""
    h = o.station_px
    z = _resample(curve, h)
    n = len(z)
    normal = 1j * _unit_tangent(z, o.tangent_sigma_px / h)  # left normal (v points down)
    m = int(np.ceil(reach / o.step_px))
    # both sides at once: the half-profiles from the station outwards, one row each
    zz, nn = np.concatenate((z, z)), np.concatenate((normal, -normal))
    f = _sample(field, zz, nn, _steps(m, o))
    d = _crossings(f, o.step_px)  # distances to the edge along +normal, then along -normal
    if bounds is not None:  # an edge on the image border is the cut, not the strip's edge
        xmin, ymin, xmax, ymax = bounds
        p = zz + nn * d
        d[(p.real < xmin) | (p.real > xmax) | (p.imag < ymin) | (p.imag > ymax)] = np.nan
    on = np.flatnonzero(f[:n, 0] >= 0.5)  # stations on the mask
    if len(on) < 4:
        return None
    lo, hi = int(on[0]), int(on[-1]) + 1  # the strip runs from the first to the last
    z, normal, a1, a2 = z[lo:hi], normal[lo:hi], d[lo:hi], d[n + lo : n + hi]
    n = hi - lo
    width = a1 + a2
    good = np.flatnonzero(width == width)  # both edges found (NaN otherwise)
    # (relative to the stations on the mask: a break between pieces has none)
    if len(good) < max(4, o.min_good_share * len(on)):
        return None
    w_med = _median(width[good])
    # Judge bumps in a frame that cannot follow them: the edges' offsets from the stations
    # smoothed over a few widths (the stations themselves may have been pulled towards a
    # bump: the coarse median leans into a blob).
    ref = _smooth(z, max(20.0, 3.0 * w_med) / h)
    delta = ((z - ref) * normal.conjugate()).real
    # the width and both edges' outward offsets from ``ref``, and their running medians
    # (window ``trend_px``, every ``trend_stride`` stations, over the stations with both
    # edges): bumps are short, so they do not move them
    vals = np.empty((3, n))
    np.add(a1, a2, out=vals[0])
    np.add(a1, delta, out=vals[1])
    np.subtract(a2, delta, out=vals[2])
    trend = _running_median(vals, good, n, o.trend_px / h, o.trend_stride)
    w_trend = trend[0]
    # Where the strip is wider than its trend, each edge may stand out beyond its own trend
    # by at most what the other does plus ``bump_margin_px``: a blob stuck on one side is
    # cut back to that side's trend, while both sides widening alike (the fin at a corner)
    # keep their midpoint.
    b = vals[1:] - trend[1:]
    bump = width - w_trend > o.bump_tol_px  # False where width is NaN
    if bump.any():
        b = np.where(bump, np.minimum(b, np.maximum(b[::-1], 0.0) + o.bump_margin_px), b)
    offset = 0.5 * ((trend[1] + b[0]) - (trend[2] + b[1])) - delta  # NaN unless both edges
    if len(good) < n:
        # one edge only (the other is the image border, or out of reach): half the width
        # trend in from it (no station off the mask comes here: its both edges are NaN)
        f1, f2 = a1 == a1, a2 == a2
        offset = np.where(f1 & ~f2, a1 - 0.5 * w_trend, offset)
        offset = np.where(f2 & ~f1, 0.5 * w_trend - a2, offset)
    # A station far narrower than the trend lies on a thread across a break, not on the
    # strip: dropped, like the stations off the mask.
    offset[width < o.min_width_share * w_trend] = np.nan
    # So is a station at the edge of a break (its centre on the blur's fringe): its
    # profiles run along the break's edge and their crossings wander (2.5 px seen).
    offset[f[lo:hi, 0] < o.min_centre_field] = np.nan
    ok = np.flatnonzero(offset == offset)
    if len(ok) < 4:
        return None
    if len(ok) < n:
        idx = np.arange(n, dtype=np.float64)
        at_ok = ok.astype(np.float64)
        offset = np.interp(idx, at_ok, offset[ok])
    offset = _smooth(offset, o.offset_sigma_px / h)
    new: CArray = z + normal * offset
    if len(ok) < n:  # bridge the dropped stations straight (their own positions may dip)
        new = np.interp(idx, at_ok, new[ok])
        if pieces:
            new = _hermite_gaps(new, ok, w_med / h, 1.0, o.break_margin_widths)
        else:
            new = _hermite_gaps(new, ok, w_med / h)
    return new, width[good]


def _hermite_gaps(
    z: CArray,
    ok: NDArray[np.intp],
    width_st: float,
    min_run: float | None = None,
    margin_widths: float = 0.5,
) -> CArray:
    """Runs of dropped stations longer than ``min_run`` (default: two widths, a break
    between pieces): replaced, with ``margin_widths`` of stations either side (where the
    pieces' ends hook), by a cubic Hermite curve that continues the pieces' own directions;
    a straight bridge would cut the chord of a bowed seam. Shorter runs (a thread, a curl)
    stay straight. Between joined pieces every break is bridged so (``min_run`` 1 station,
    half a width back): a straight bridge over a short break kept the stations next to it,
    whose profiles cross the piece's slanted end cap and do not see a blob of melt at the
    end as one-sided (it pulled the centre up to 4.4 px off; margins of 0.25 and 0.75 widths
    scored worse on the cached wrist masks)."""
    run = max(4.0, 2.0 * width_st) if min_run is None else min_run
    jumps = np.flatnonzero(ok[1:] - ok[:-1] > run)
    if not len(jumps):
        return z
    out = z.copy()
    n = len(z)
    margin = int(np.ceil(margin_widths * width_st))
    look = max(3, margin)
    for g in jumps:
        a, b = int(ok[g]) - margin, int(ok[g + 1]) + margin
        if a - look < 0 or b + look > n - 1:
            continue
        p0, p1 = z[a], z[b]
        chord = abs(p1 - p0)
        t0, t1 = z[a] - z[a - look], z[b + look] - z[b]
        t0 *= chord / max(abs(t0), 1e-12)
        t1 *= chord / max(abs(t1), 1e-12)
        u = np.linspace(0.0, 1.0, b - a + 1)
        u2, u3 = u * u, u * u * u
        out[a : b + 1] = (
            (2 * u3 - 3 * u2 + 1) * p0
            + (u3 - 2 * u2 + u) * t0
            + (3 * u2 - 2 * u3) * p1
            + (u3 - u2) * t1
        )
    return out


def _crop_hull(comps: list[Component], origin: tuple[int, int]) -> NDArray[np.int32] | None:
    """The convex hull of the components' pixels, in the crop of ``origin``, from their
    borders (None when one of them does not carry its border)."""
    borders: list[NDArray[np.int32]] = []
    for c in comps:
        if c.border is None:
            return None
        borders.append(c.border)
    pts = borders[0] if len(borders) == 1 else np.concatenate(borders)
    hull = np.asarray(cv2.convexHull(pts - np.array(origin, np.int32)), np.int32).reshape(-1, 2)
    # Start at the rightmost (then lowest) vertex, where OpenCV's hull of a point set starts
    # (a border's hull starts where the border does): which end of a farthest pair comes
    # first, and so the direction the coarse bins run, is then that of the pixels' hull.
    start = int(np.argmax(hull[:, 0].astype(np.int64) * 65536 + hull[:, 1]))
    out: NDArray[np.int32] = np.concatenate((hull[start:], hull[:start])) if start else hull
    return out


def _pixels(crop: NDArray[np.uint8]) -> Array:
    """Pixel centres (N, 2) of a 0/1 crop, row by row."""
    out: Array = cv2.findNonZero(crop).reshape(-1, 2).astype(np.float64)
    return out


def _bounds(
    touches_border: bool, origin: tuple[int, int], image_size: tuple[int, int]
) -> tuple[float, float, float, float] | None:
    """Crop coordinates within which a crossing is the strip's edge, not the image's cut."""
    if not touches_border:
        return None
    x0, y0 = origin
    w_img, h_img = image_size
    near = 1.0  # within a pixel of the image edge a crossing is the cut (as the outline)
    return (near - 0.5 - x0, near - 0.5 - y0, w_img - 0.5 - near - x0, h_img - 0.5 - near - y0)


def fast_strip_centerline(
    comp: Component,
    image_size: tuple[int, int],
    spacing_px: float = 1.0,
    opts: FastOptions | None = None,
) -> tuple[Array, float] | None:
    """Centerline (N, 2) in image pixels, tip to tip, ``spacing_px`` apart, and the median
    width, of one strip-shaped component; None where this method does not apply (the strip
    folds back over its end-to-end axis, or too little of it has two edges): the caller then
    uses the outline method."""
    o = opts or _DEFAULTS
    coarse = _coarse(_pixels(comp.crop), o, hull=_crop_hull([comp], comp.origin))
    if coarse is None:
        return None
    return _centerline(
        comp.crop, comp.origin, comp.blob.touches_border, image_size, coarse, spacing_px, o
    )


def _centerline(
    crop: NDArray[np.uint8],
    origin: tuple[int, int],
    touches_border: bool,
    image_size: tuple[int, int],
    coarse: tuple[CArray, float],
    spacing_px: float,
    o: FastOptions,
    pieces: bool = False,
) -> tuple[Array, float] | None:
    """Refinement rounds and tips from the coarse curve (crop coordinates)."""
    field = _field(crop, origin, image_size, o.blur_sigma_px)
    curve, width = coarse
    x0, y0 = origin
    bounds = _bounds(touches_border, origin, image_size)
    # The coarse curve's last bins hold only a corner of a slanted or forked end cap and
    # pull its ends aside; cut them, and prolong the rest along its direction over a few
    # widths (over 6 px, the end's own hook set the direction: up to 8 px off at a fin).
    curve = _trim(curve, o.coarse_trim * width / o.bin_px)

    for k in range(o.rounds):
        if k > 0:
            # The last stations see the end cap, not the sides, and may hook: cut them and
            # let this round's profiles decide again how far the sides run parallel.
            curve = _trim(curve, o.end_trim * width / o.station_px)
        # prolong the ends so that the stations run past the strip's tips
        grow = (o.end_trim + 0.5 + (o.coarse_trim if k == 0 else 0.0)) * width + o.reach_margin_px
        d = _ends_dir(curve, _look(width, o.bin_px if k == 0 else o.station_px, o))
        curve = np.concatenate(([curve[0] + d[0] * grow], curve, [curve[-1] + d[1] * grow]))
        reach = o.reach * width + o.reach_margin_px
        res = _refine(curve, field, reach, o, bounds, pieces)
        if res is None:
            return None
        curve, widths = res
        width = _median(widths)
    # tips: from a little inside the ends (past any hook) straight on to the strip's end
    curve = _trim(curve, o.end_trim * width / o.station_px)
    d = _ends_dir(curve, _look(width, o.station_px, o))
    m = int(np.ceil((2.0 * width + 6.0) / o.step_px))
    f = _sample(field, curve[[0, -1]], d, _steps(m, o))
    reach = _crossings(f, o.step_px)
    reach[reach != reach] = 0.0  # no crossing within reach: the tip stays where it is
    tips = curve[[0, -1]] + d * reach
    line = _resample(np.concatenate(([tips[0]], curve, [tips[1]])), spacing_px) + (x0 + 1j * y0)
    out: Array = line.view(np.float64).reshape(-1, 2)
    return out, width


# --- a seam broken into pieces ---------------------------------------------------------------


@dataclass(frozen=True)
class JoinRules:
    """Which blobs continue the main strip across a break (seam_path.PathOptions' join_*)."""

    gap_px: float = 40.0  # longest break bridged to a short blob (its direction unknown)
    long_gap_px: float = 250.0  # longest break bridged to an elongated piece in line
    angle_deg: float = 25.0  # pieces must lie ahead within this angle of the line's end
    min_elongation: float = 2.5  # shorter blobs are stubs (direction unknown)
    min_length_px: float = 20.0


@dataclass(frozen=True)
class FastSeam:
    """The seam's centerline from one or several pieces in line, and the blobs left out."""

    centerline_px: Array
    width_px: float
    joined: list[Component]  # the main strip first
    not_joined: list[tuple[Component, str]]  # with the reason (the JSON's blobs_ignored)


def _axis(comp: Component) -> tuple[complex, complex]:
    """A blob's farthest pair of pixels (image coordinates, complex)."""
    hull = _crop_hull([comp], comp.origin)
    a, b, _ = _ends(_pixels(comp.crop) if hull is None else np.empty((0, 2)), hull)
    o = complex(*comp.origin)
    return a + o, b + o


def _unit(z: complex) -> complex:
    return z / max(abs(z), 1e-12)


def _pick_pieces(
    main: Component,
    coarse: tuple[CArray, float],
    others: list[Component],
    rules: JoinRules,
    bin_px: float,
) -> tuple[list[Component], list[tuple[Component, str]]]:
    """The pieces that continue the main strip, greedily, nearest break first, as
    seam_path's outline method judges them: a piece's near end within ``gap_px`` (a stub)
    or ``long_gap_px`` (an elongated piece running along the line, starting near its
    extension) of an end of the line, its middle ahead of that end within ``angle_deg``.
    The line's ends are judged a width and three widths back from the tips (the last
    pixels of a strip at a break hook)."""
    curve, width = coarse
    c = curve + complex(*main.origin)
    w = max(width, 4.0)
    k1 = min(len(c) - 2, max(1, int(round(w / bin_px))))
    k3 = min(len(c) - 1, max(k1 + 1, int(round(3 * w / bin_px))))
    ends = []
    for anchor, back, tip in ((c[k1], c[k3], c[0]), (c[-1 - k1], c[-1 - k3], c[-1])):
        d = _unit(anchor - back)
        ends.append((complex(tip + 0.5 * bin_px * d), complex(anchor), d))
    cos_max = float(np.cos(np.deg2rad(rules.angle_deg)))
    info = []
    for comp in others:
        b = comp.blob
        stub = b.elongation < rules.min_elongation or b.length_px < rules.min_length_px
        info.append((comp, _axis(comp), complex(*b.centroid_px), stub))
    joined = [main]
    while info:
        best = None
        for idx, (_, (p, q), mid, stub) in enumerate(info):
            for e, (tip, anchor, d) in enumerate(ends):
                near, far = (p, q) if abs(p - tip) <= abs(q - tip) else (q, p)
                dist = abs(near - tip)
                if dist > (rules.gap_px if stub else rules.long_gap_px):
                    continue
                ahead = mid - anchor
                if abs(ahead) < 1e-9 or (_unit(ahead) * d.conjugate()).real < cos_max:
                    continue
                if dist > rules.gap_px:
                    lateral = abs(((near - anchor) * d.conjugate()).imag)
                    own = (_unit(far - near) * d.conjugate()).real
                    if own < cos_max or lateral > max(2 * w, 0.15 * dist):
                        continue
                if best is None or dist < best[0]:
                    best = (dist, idx, e, near, far)
        if best is None:
            break
        _, idx, e, near, far = best
        comp, _, _, stub = info.pop(idx)
        joined.append(comp)
        d = _unit(far - ends[e][1]) if stub else _unit(far - near)
        ends[e] = (far, far - w * d, d)
    loose = [
        (
            comp,
            "not elongated"
            if comp.blob.elongation < rules.min_elongation
            else "another elongated blob, not in line",
        )
        for comp, _, _, _ in info
    ]
    return joined, loose


def _union(comps: list[Component]) -> tuple[NDArray[np.uint8], tuple[int, int]]:
    """The pieces' crops in one crop over their joint bounding box."""
    x0 = min(c.origin[0] for c in comps)
    y0 = min(c.origin[1] for c in comps)
    x1 = max(c.origin[0] + c.crop.shape[1] for c in comps)
    y1 = max(c.origin[1] + c.crop.shape[0] for c in comps)
    crop = np.zeros((y1 - y0, x1 - x0), np.uint8)
    for c in comps:
        h, w = c.crop.shape
        sub = crop[c.origin[1] - y0 : c.origin[1] - y0 + h, c.origin[0] - x0 : c.origin[0] - x0 + w]
        np.bitwise_or(sub, c.crop, out=sub)
    return crop, (x0, y0)


def fast_seam_centerline(
    main: Component,
    others: list[Component],
    image_size: tuple[int, int],
    spacing_px: float = 1.0,
    rules: JoinRules | None = None,
    opts: FastOptions | None = None,
) -> FastSeam | None:
    """The seam's centerline from the main strip and the pieces in line with it (other
    sizable blobs, largest first): their union's pixels give one coarse line along the
    joined pieces' end-to-end axis, the normal-profile rounds drop the stations in the
    breaks (no mask there) and bridge them. None where the method does not apply (the main
    strip, or the joined pieces, fold back over that axis: pieces side by side): the caller
    then uses the outline method."""
    o = opts or _DEFAULTS
    coarse = _coarse(_pixels(main.crop), o, hull=_crop_hull([main], main.origin))
    if coarse is None:
        return None
    joined, loose = (
        _pick_pieces(main, coarse, others, rules or JoinRules(), o.bin_px)
        if others
        else ([main], [])
    )
    if len(joined) == 1:
        crop, origin = main.crop, main.origin
    else:
        crop, origin = _union(joined)
        coarse = _coarse(_pixels(crop), o, pieces=True, hull=_crop_hull(joined, origin))
        if coarse is None:
            return None
    touches = any(c.blob.touches_border for c in joined)
    res = _centerline(crop, origin, touches, image_size, coarse, spacing_px, o, len(joined) > 1)
    if res is None:
        return None
    return FastSeam(res[0], res[1], joined, loose)
