"""seam_fastpath's coarse curve, refinement rounds and tips, compiled with numba.

Each round is the same few dozen steps over a few hundred stations (see seam_fastpath's
docstring, steps 2-4). As numpy whole-array calls they cost ~0.6 ms a round on a wrist mask,
most of it the fixed cost of ~100 calls on short arrays; as compiled loops ~0.17 ms, most of
it the bilinear samples of the profiles. The loops also stop where they may: a profile is
sampled outwards only up to its first 0.5 crossing, not over its whole reach.

The arithmetic is that of the numpy version it replaced, in double precision. Two steps
are cheaper and not bit-equal: a profile is walked two samples at a time (the sample
between decides at the drop), and the wide smoothing that bumps are judged against is
evaluated every sigma / 8 stations and interpolated. On 280 masks (bench sets and demo
masks) the centerlines moved by at most 0.004 px, and 0.18 px on one mask whose blurred
edge dips below 0.5 and back within a step.

``NUMBA_DISABLE_JIT=1`` runs the same functions as plain Python (slow; for a debugger).
Compiled code is cached beside this file (or in numba's user cache where that is read-only),
so a process pays the compilation once per machine, and loads it at import after that.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit
from numpy.typing import NDArray

Array = NDArray[np.float64]
CArray = NDArray[np.complex128]


class RoundParams(NamedTuple):
    """seam_fastpath.FastOptions' fields that the rounds use (pixels unless named)."""

    bin_px: float
    station_px: float
    step_px: float
    rounds: int
    tangent_sigma_px: float
    offset_sigma_px: float
    end_trim: float
    end_look_widths: float
    coarse_trim: float
    min_centre_field: float
    reach: float
    reach_margin_px: float
    trend_px: float
    trend_stride: int
    thread_trend_px: float
    bump_tol_px: float
    bump_margin_px: float
    min_width_share: float
    min_good_share: float
    break_margin_widths: float
    fan_max_px: float
    fan_tol_px: float
    fan_min_excess: float
    fan_side_excess: float
    fan_flat_share: float


_jit = njit(cache=True, nogil=True)


@_jit
def _kernel(sigma: float) -> Array:
    """app.vision.smoothing.gaussian_kernel of ``sigma`` rounded to 3 decimals."""
    sigma = round(sigma, 3)
    radius = max(1, int(4.0 * sigma + 0.5))
    k = np.empty(2 * radius + 1)
    total = 0.0
    for i in range(2 * radius + 1):
        x = (i - radius) / sigma
        k[i] = math.exp(-0.5 * x * x)
        total += k[i]
    return k / total


@_jit
def _smooth(z: Array | CArray, sigma: float) -> Array | CArray:
    """Gaussian smoothing of a 1-D real or complex signal, ends repeated."""
    k = _kernel(sigma)
    r = len(k) // 2
    n = len(z)
    out = np.empty_like(z)
    for i in range(n):
        acc = z[0] * 0.0
        if r <= i < n - r:  # the kernel lies inside: no clamping
            for j in range(len(k)):
                acc += k[j] * z[i + j - r]
        else:
            for j in range(len(k)):
                acc += k[j] * z[min(max(i + j - r, 0), n - 1)]
        out[i] = acc
    return out


@_jit
def _smooth_curve(z: CArray, sigma: float) -> CArray:
    """``_smooth`` of a smooth curve over a wide ``sigma`` (samples; hundreds of taps),
    evaluated every sigma / 8 samples and interpolated linearly between."""
    n = len(z)
    every = max(1, int(sigma / 8.0))
    if every == 1 or n < 3 * every:
        return _smooth(z, sigma)
    k = _kernel(sigma)
    r = len(k) // 2
    at = np.arange(0, n + every - 1, every)
    at[-1] = n - 1
    vals = np.empty(len(at), np.complex128)
    for c in range(len(at)):
        i = at[c]
        acc = 0j
        for j in range(len(k)):
            acc += k[j] * z[min(max(i + j - r, 0), n - 1)]
        vals[c] = acc
    return _interp_at(n, at, vals)


@_jit
def _unit_tangent(z: CArray, sigma: float) -> CArray:
    """Unit tangents: the central difference of the curve smoothed over ``sigma`` samples,
    the raw curve's ends repeated (seam_fastpath's derivative kernel)."""
    k = _kernel(sigma)
    r = len(k) // 2
    n = len(z)
    out = np.empty(n, np.complex128)
    for i in range(n):
        acc = 0j
        for j in range(len(k)):
            acc += k[j] * (
                z[min(max(i + j - r + 1, 0), n - 1)] - z[min(max(i + j - r - 1, 0), n - 1)]
            )
        out[i] = acc / max(abs(acc), 1e-12)
    return out


@_jit
def _resample(z: CArray, spacing: float) -> CArray:
    """Uniform arc-length resampling of a polyline, ends kept (np.interp over arc length)."""
    m = len(z)
    s = np.empty(m)
    s[0] = 0.0
    for i in range(1, m):
        s[i] = s[i - 1] + abs(z[i] - z[i - 1])
    n = max(2, int(s[-1] / spacing + 0.5) + 1)
    step = s[-1] / (n - 1)
    out = np.empty(n, np.complex128)
    j = 0
    for k in range(n):
        t = k * step
        while j < m - 2 and s[j + 1] <= t:
            j += 1
        ds = s[j + 1] - s[j]
        if t >= s[-1]:
            out[k] = z[-1]
        elif ds > 0:
            out[k] = z[j] + (z[j + 1] - z[j]) * ((t - s[j]) / ds)
        else:
            out[k] = z[j]
    return out


@_jit
def _interp_at(n: int, at: NDArray[np.intp], values: Array | CArray) -> Array | CArray:
    """np.interp(arange(n), at, values) for increasing integer ``at``."""
    out = np.empty(n, values.dtype)
    j = 0
    last = len(at) - 1
    for i in range(n):
        if i <= at[0]:
            out[i] = values[0]
        elif i >= at[last]:
            out[i] = values[last]
        else:
            while at[j + 1] < i:
                j += 1
            out[i] = values[j] + (values[j + 1] - values[j]) * ((i - at[j]) / (at[j + 1] - at[j]))
    return out


@_jit
def _median(a: Array) -> float:
    b = np.sort(a)
    n = len(b)
    return float(b[n // 2]) if n % 2 else 0.5 * (b[n // 2 - 1] + b[n // 2])


@_jit
def _bilinear(field: NDArray[np.float32], x: float, y: float) -> float:
    """The field at (x, y), bilinear. Outside the crop's pixels it is 0: the caller's field
    is 0 on the crop's outer ring (seam_fastpath._field), so a sample that needs a pixel
    beyond the crop mixes only zeros. (One short branch: small enough to be inlined into
    the profile walks, which a pixel-by-pixel border case was not, at 2.5x the cost.)"""
    h, w = field.shape
    if x >= 0.0 and y >= 0.0:
        ix, iy = int(x), int(y)
        if ix + 1 < w and iy + 1 < h:
            fx, fy = x - ix, y - iy
            top = field[iy, ix] + fx * (field[iy, ix + 1] - field[iy, ix])
            bottom = field[iy + 1, ix] + fx * (field[iy + 1, ix + 1] - field[iy + 1, ix])
            return top + fy * (bottom - top)
    return 0.0


@_jit
def _crossing(field: NDArray[np.float32], z: complex, d: complex, steps: int, step: float) -> float:
    """Distance from ``z`` along unit ``d`` to the first 0.5 crossing of the field, sampled
    every ``step`` over ``steps`` steps and interpolated linearly; NaN where there is none
    (or ``z`` itself is off the mask). The walk looks at every other sample and, where it
    has dropped below 0.5, at the one between: half the samples, the same crossing (unless
    the field dips below 0.5 and back within two steps, which the blur rules out on a
    filled blob)."""
    prev = _bilinear(field, z.real, z.imag)
    if prev < 0.5:
        return np.nan
    j = 2
    while j <= steps + 1:
        jj = min(j, steps)
        p = z + d * (jj * step)
        f = _bilinear(field, p.real, p.imag)
        if f < 0.5:
            if jj == j:  # the sample between decides which step the crossing lies in
                p = z + d * ((j - 1) * step)
                mid = _bilinear(field, p.real, p.imag)
                if mid >= 0.5:
                    return (j - 1 + (mid - 0.5) / max(mid - f, 1e-6)) * step
                return (j - 2 + (prev - 0.5) / max(prev - mid, 1e-6)) * step
            return (jj - 1 + (prev - 0.5) / max(prev - f, 1e-6)) * step
        if jj < j:
            break
        prev = f
        j += 2
    return np.nan


@_jit
def _running_median(
    vals: Array, good: NDArray[np.intp], n: int, window: float, stride: int
) -> Array:
    """Running medians of the rows of ``vals`` (k, n) over ``window`` of the stations
    ``good``, taken every ``stride`` of them and interpolated to all ``n`` stations."""
    ng = len(good)
    win = min(max(3, int(window) | 1), ng - 1 + ng % 2)
    count = (ng - win + stride - 1) // stride + 1  # len(arange(0, ng - win + stride, stride))
    starts = np.arange(count) * stride
    starts[-1] = ng - win
    at = np.empty(count, np.intp)
    for c in range(count):
        at[c] = good[starts[c] + win // 2]
    rows = vals.shape[0]
    out = np.empty((rows, n))
    med = np.empty(count)
    window_vals = np.empty(win)
    for r in range(rows):
        for c in range(count):
            for i in range(win):  # insertion sort: a window is a few dozen values
                v = vals[r, good[starts[c] + i]]
                j = i - 1
                while j >= 0 and window_vals[j] > v:
                    window_vals[j + 1] = window_vals[j]
                    j -= 1
                window_vals[j + 1] = v
            med[c] = window_vals[win // 2]
        out[r] = _interp_at(n, at, med)
    return out


@_jit
def _hermite_gaps(
    z: CArray,
    ok: NDArray[np.intp],
    width_st: float,
    min_run: float,
    margin_widths: float,
    thread: NDArray[np.bool_],
) -> CArray:
    """Runs of dropped stations longer than ``min_run`` (< 0: two widths, a break between
    pieces), and runs over a thread (``thread``: the mask goes on across a break in a
    sliver), are replaced, with ``margin_widths`` of stations either side (where the
    pieces' ends hook), by a cubic Hermite curve that continues the pieces' own directions;
    a straight bridge would cut the chord of a bowed seam. Shorter runs (a curl) stay
    straight. Between joined pieces every break is bridged so (``min_run`` 1 station, half
    a width back): a straight bridge over a short break kept the stations next to it, whose
    profiles cross the piece's slanted end cap and do not see a blob of melt at the end as
    one-sided (it pulled the centre up to 4.4 px off; margins of 0.25 and 0.75 widths
    scored worse on the cached wrist masks). ``width_st``: the strip's width in stations."""
    run = max(4.0, 2.0 * width_st) if min_run < 0 else min_run
    out = z.copy()
    n = len(z)
    margin = int(math.ceil(margin_widths * width_st))
    look = max(3, margin)
    for g in range(len(ok) - 1):
        if ok[g + 1] - ok[g] <= run and not thread[ok[g] + 1 : ok[g + 1]].any():
            continue
        a, b = ok[g] - margin, ok[g + 1] + margin
        if a - look < 0 or b + look > n - 1:
            continue
        p0, p1 = z[a], z[b]
        chord = abs(p1 - p0)
        t0, t1 = z[a] - z[a - look], z[b + look] - z[b]
        t0 *= chord / max(abs(t0), 1e-12)
        t1 *= chord / max(abs(t1), 1e-12)
        for i in range(b - a + 1):
            u = i / (b - a)
            u2, u3 = u * u, u * u * u
            out[a + i] = (
                (2 * u3 - 3 * u2 + 1) * p0
                + (u3 - 2 * u2 + u) * t0
                + (3 * u2 - 2 * u3) * p1
                + (u3 - u2) * t1
            )
    return out


@_jit
def _outside(p: complex, bounds: Array) -> bool:
    """Whether ``p`` lies outside xmin, ymin, xmax, ymax (False for NaN)."""
    return p.real < bounds[0] or p.real > bounds[2] or p.imag < bounds[1] or p.imag > bounds[3]


@_jit
def _end_fan(width: Array, trend: Array, side: int, h: float, o: RoundParams) -> int:
    """The station half a trend window inside the start of a fan at an end (``side`` 0: the
    last station's end, 1: the first's), -1 where the strip does not end in one: the
    stations from the end inwards wider than the width trend ``fan_max_px`` in (by
    ``fan_tol_px``, or a tenth of it), by more than ``fan_min_excess`` of it at their
    widest, over less than ``fan_max_px``. ``width``: NaN where an edge is missing
    (skipped)."""
    n = len(width)
    far = int(o.fan_max_px / h)
    half = max(1, int(0.5 * o.trend_px / h))
    if n < 2 * (far + half):  # a short strip: no stretch before a fan to judge it by
        return -1
    step = -1 if side == 0 else 1
    end = n - 1 if side == 0 else 0
    base = trend[0, end + step * far]
    tol = max(o.fan_tol_px, 0.1 * base)
    peak = 0.0
    for k in range(far):
        i = end + step * k
        if width[i] != width[i]:
            continue
        if width[i] <= base + tol:
            if peak < o.fan_min_excess * base or k < 2:
                return -1
            return i + step * half
        peak = max(peak, width[i] - base)
    return -1


@_jit
def _mean_centre(
    z: CArray, normal: CArray, vals: Array, delta: Array, at: int, step: int
) -> complex:
    """The mean of the midpoints between the edges over the three stations from ``at``
    ``step`` wise (NaN where none has both edges)."""
    acc = 0j
    count = 0
    for k in range(3):
        i = at + step * k
        if 0 <= i < len(z) and vals[0, i] == vals[0, i]:
            a1 = vals[1, i] - delta[i]
            a2 = vals[2, i] + delta[i]
            acc += z[i] + normal[i] * (0.5 * (a1 - a2))
            count += 1
    return acc / count if count else complex(np.nan, np.nan)


@_jit
def _hold_end_fans(
    z: CArray,
    normal: CArray,
    ref: CArray,
    vals: Array,
    delta: Array,
    trend: Array,
    h: float,
    o: RoundParams,
) -> None:
    """Where the strip widens into a fan at an end (the melt squeezed out at the frame's
    outer corner: over its last 20-80 px the width grows to two or three times the
    strip's) on one side only, each edge over the fan is judged against where it ran
    before the fan, in place: the trends of the width and of the edges are held at their
    values half a trend window inside the fan's start (``_end_fan``), and the edges are
    measured from a straight line there, along the centres of the stretch before. Left
    alone, the running medians follow a fan as long as their window, and the frame (the
    stations smoothed over a few widths) follows the stations into it: the straight edge
    seemed to widen as much as the other, and the centre ran into the fan's side.
    Against the held trends the bump rule cuts the widening edge back to what the
    straight one does.

    One side only: at their widest over the fan, one edge stands out from its held trend
    by more than ``fan_side_excess`` of the width trend, the other by less than
    ``fan_flat_share`` of that. A fan that both sides make (one earlier, or less) keeps
    its midpoint: on the simulated station's masks the true centre runs there, also
    where one edge keeps straight and the seam's wave takes the centre towards the other
    (held from 1.5 widths on one side, one of 158 first-look masks went 9 px off; from
    one width, four went 5-9 px off)."""
    n = vals.shape[1]
    for side in range(2):
        src = _end_fan(vals[0], trend, side, h, o)
        if src < 0:
            continue
        step = -1 if side == 0 else 1
        end = n - 1 if side == 0 else 0
        # the frame's line: through the frame at the fan's start, along the centres of the
        # stretch before (the frame itself bends there already: it is the stations
        # smoothed over a few widths, and they lean into the fan)
        span = 2 * max(1, int(0.5 * o.trend_px / h))
        inner = src + step * span
        near = _mean_centre(z, normal, vals, delta, src, step)
        back = _mean_centre(z, normal, vals, delta, inner, -step)
        t = (near - back) if step < 0 else (back - near)
        if t != t or abs(t) < 1e-9:
            continue
        t = t / abs(t)
        q = ref[src]
        top1 = 0.0
        top2 = 0.0
        count = abs(end - src)
        d = np.empty(count)
        for k in range(count):
            i = src - step * (k + 1)
            # the station's offset from the line, along its own normal
            sin_n = (normal[i] * t.conjugate()).imag
            d[k] = ((z[i] - q) * t.conjugate()).imag / max(sin_n, 0.5)
            e1 = vals[1, i] + d[k] - delta[i] - trend[1, src]
            e2 = vals[2, i] - d[k] + delta[i] - trend[2, src]
            if e1 == e1 and e2 == e2:
                top1 = max(top1, e1)
                top2 = max(top2, e2)
        big, small = max(top1, top2), min(top1, top2)
        base = trend[0, src]
        if big < o.fan_side_excess * base or small > o.fan_flat_share * big:
            continue
        for k in range(count):
            i = src - step * (k + 1)
            trend[0, i] = trend[0, src]
            trend[1, i] = trend[1, src]
            trend[2, i] = trend[2, src]
            vals[1, i] += d[k] - delta[i]
            vals[2, i] -= d[k] - delta[i]
            delta[i] = d[k]


@_jit
def _refine(
    curve: CArray,
    field: NDArray[np.float32],
    reach: float,
    o: RoundParams,
    bounds: Array,
    pieces: bool,
) -> tuple[bool, CArray, Array]:
    """One round (seam_fastpath's docstring, step 3): (False, ...) when too few stations
    have both edges. ``bounds``: xmin, ymin, xmax, ymax of crossings that are the strip's
    edges (empty: the strip does not touch the image border)."""
    h = o.station_px
    z = _resample(curve, h)
    n = len(z)
    normal = 1j * _unit_tangent(z, o.tangent_sigma_px / h)
    m = int(math.ceil(reach / o.step_px))
    d1 = np.empty(n)
    d2 = np.empty(n)
    centre = np.empty(n)
    n_on = 0
    lo, hi = -1, -1
    for i in range(n):
        centre[i] = _bilinear(field, z[i].real, z[i].imag)
        if centre[i] >= 0.5:
            n_on += 1
            if lo < 0:
                lo = i
            hi = i + 1
            d1[i] = _crossing(field, z[i], normal[i], m, o.step_px)
            d2[i] = _crossing(field, z[i], -normal[i], m, o.step_px)
        else:
            d1[i] = np.nan
            d2[i] = np.nan
        if len(bounds):  # an edge on the image border is the cut, not the strip's edge
            if _outside(z[i] + normal[i] * d1[i], bounds):
                d1[i] = np.nan
            if _outside(z[i] - normal[i] * d2[i], bounds):
                d2[i] = np.nan
    empty_c = np.empty(0, np.complex128)
    empty = np.empty(0)
    if n_on < 4:
        return False, empty_c, empty
    z, normal, a1, a2, centre = z[lo:hi], normal[lo:hi], d1[lo:hi], d2[lo:hi], centre[lo:hi]
    n = hi - lo
    width = a1 + a2
    good = np.flatnonzero(width == width)
    if len(good) < max(4, o.min_good_share * n_on):
        return False, empty_c, empty
    w_good = width[good]
    w_med = _median(w_good)
    # Bumps are judged in a frame that cannot follow them: the edges' offsets from the
    # stations smoothed over a few widths (the stations themselves may have been pulled
    # towards a bump: the coarse median leans into a blob). The width and both edges'
    # offsets get running medians over ``trend_px``: bumps are short, they do not move them.
    ref = _smooth_curve(z, max(20.0, 3.0 * w_med) / h)
    vals = np.empty((3, n))
    delta = np.empty(n)
    for i in range(n):
        delta[i] = ((z[i] - ref[i]) * normal[i].conjugate()).real
        vals[0, i] = a1[i] + a2[i]
        vals[1, i] = a1[i] + delta[i]
        vals[2, i] = a2[i] - delta[i]
    trend = _running_median(vals, good, n, o.trend_px / h, o.trend_stride)
    # a thread across a break is judged against the width over a longer stretch, which a
    # thread as long as the trend's window cannot pull down
    thread_ref = _running_median(vals[:1], good, n, o.thread_trend_px / h, o.trend_stride)[0]
    _hold_end_fans(z, normal, ref, vals, delta, trend, h, o)
    offset = np.empty(n)
    thread = np.zeros(n, np.bool_)
    for i in range(n):
        b1 = vals[1, i] - trend[1, i]
        b2 = vals[2, i] - trend[2, i]
        # Where the strip is wider than its trend, each edge may stand out beyond its own
        # trend by at most what the other does plus ``bump_margin_px``: a blob stuck on one
        # side is cut back to that side's trend, while both sides widening alike (the fin
        # at a corner) keep their midpoint.
        if width[i] - trend[0, i] > o.bump_tol_px:
            b1, b2 = (
                min(b1, max(b2, 0.0) + o.bump_margin_px),
                min(b2, max(b1, 0.0) + o.bump_margin_px),
            )
        off = 0.5 * ((trend[1, i] + b1) - (trend[2, i] + b2)) - delta[i]
        f1, f2 = a1[i] == a1[i], a2[i] == a2[i]
        if f1 and not f2:  # one edge only: half the width trend in from it
            off = a1[i] - 0.5 * trend[0, i]
        elif f2 and not f1:
            off = 0.5 * trend[0, i] - a2[i]
        if width[i] < o.min_width_share * max(trend[0, i], thread_ref[i]):  # a thread
            off = np.nan
            thread[i] = True
        if centre[i] < o.min_centre_field:  # on a break's fringe
            off = np.nan
        offset[i] = off
    ok = np.flatnonzero(offset == offset)
    if len(ok) < 4:
        return False, empty_c, empty
    if len(ok) < n:
        offset = _interp_at(n, ok, offset[ok])
    offset = _smooth(offset, o.offset_sigma_px / h)
    new = z + normal * offset
    if len(ok) < n:  # bridge the dropped stations straight (their own positions may dip)
        new = _interp_at(n, ok, new[ok])
        if pieces:
            new = _hermite_gaps(new, ok, w_med / h, 1.0, o.break_margin_widths, thread)
        else:
            new = _hermite_gaps(new, ok, w_med / h, -1.0, o.break_margin_widths, thread)
    return True, new, w_good


@_jit
def _trim(z: CArray, count: float) -> CArray:
    """``count`` samples off both ends of a polyline that has at least four times as many."""
    k = int(count)
    return z[k : len(z) - k] if len(z) > 4 * k else z


@_jit
def _look(width: float, spacing: float, o: RoundParams) -> int:
    """Samples ``spacing`` apart over which the direction out of an end is taken."""
    return max(1, int(round(max(6.0, o.end_look_widths * width) / spacing)))


@_jit
def _ends_dir(z: CArray, look: int) -> tuple[complex, complex]:
    """Unit directions out of both ends of a polyline, over ``look`` samples."""
    k = min(look, len(z) - 1)
    a = z[0] - z[k]
    b = z[-1] - z[-1 - k]
    return a / max(abs(a), 1e-12), b / max(abs(b), 1e-12)


@_jit
def _prolong(z: CArray, d0: complex, d1: complex, grow: float) -> CArray:
    out = np.empty(len(z) + 2, np.complex128)
    out[0] = z[0] + d0 * grow
    out[1:-1] = z
    out[-1] = z[-1] + d1 * grow
    return out


@_jit
def refine_centerline(
    field: NDArray[np.float32],
    curve: CArray,
    width: float,
    bounds: Array,
    spacing_px: float,
    o: RoundParams,
    pieces: bool,
) -> tuple[bool, CArray, float]:
    """Refinement rounds and tips from the coarse curve (crop coordinates, complex), the
    centerline resampled ``spacing_px`` apart, and the median width: seam_fastpath's
    docstring, steps 3 and 4. (False, ...) where too few stations have both edges."""
    # the coarse curve's last bins hold only a corner of a slanted or forked end cap
    curve = _trim(curve, o.coarse_trim * width / o.bin_px)
    for k in range(o.rounds):
        if k > 0:  # the last stations see the end cap, not the sides, and may hook
            curve = _trim(curve, o.end_trim * width / o.station_px)
        grow = (o.end_trim + 0.5 + (o.coarse_trim if k == 0 else 0.0)) * width
        d0, d1 = _ends_dir(curve, _look(width, o.bin_px if k == 0 else o.station_px, o))
        curve = _prolong(curve, d0, d1, grow + o.reach_margin_px)
        reach = o.reach * width + o.reach_margin_px
        ok, curve, widths = _refine(curve, field, reach, o, bounds, pieces)
        if not ok:
            return False, curve, 0.0
        width = _median(widths)
    # tips: from a little inside the ends (past any hook) straight on to the strip's end
    curve = _trim(curve, o.end_trim * width / o.station_px)
    d0, d1 = _ends_dir(curve, _look(width, o.station_px, o))
    m = int(math.ceil((2.0 * width + 6.0) / o.step_px))
    r0 = _crossing(field, curve[0], d0, m, o.step_px)
    r1 = _crossing(field, curve[-1], d1, m, o.step_px)
    # no crossing within reach: the tip stays where it is
    r0 = 0.0 if r0 != r0 else r0
    r1 = 0.0 if r1 != r1 else r1
    line = _resample(_prolong(curve, d0 * r0, d1 * r1, 1.0), spacing_px)
    return True, line, width


@_jit
def coarse_curve(
    pix: NDArray[np.int32],
    a: complex,
    far: complex,
    dist: float,
    bin_px: float,
    fold_gap_px: float,
    fold_share: float,
    pieces: bool,
) -> tuple[bool, CArray, float]:
    """seam_fastpath's coarse centerline (its docstring, step 2) from the blob's pixel
    centres ``pix`` (N, 2) and the farthest pair ``a``, ``far`` ``dist`` apart: per bin of
    ``bin_px`` along the axis, the median across it, from a counting sort by bin and a
    sort within each bin. Returns (False, ...) when a bin is empty (and not ``pieces``:
    bins in the gaps between pieces are interpolated) or holds two runs across the axis (the
    strip folds back over it), else the curve and the bins' median extent across the axis
    (+1 px)."""
    n = pix.shape[0]
    u = (far - a) / dist
    uc = u.conjugate()
    n_bins = int(dist // bin_px) + 1
    b = np.empty(n, np.intp)
    across = np.empty(n)
    low = np.inf
    for i in range(n):
        w = (complex(pix[i, 0], pix[i, 1]) - a) * uc
        k = int(w.real * (1.0 / bin_px))  # >= 0: a is an end of the farthest pair
        b[i] = min(max(k, 0), n_bins - 1)
        across[i] = w.imag
        low = min(low, w.imag)
    counts = np.zeros(n_bins, np.intp)
    for i in range(n):
        counts[b[i]] += 1
    starts = np.empty(n_bins, np.intp)
    total = 0
    for k in range(n_bins):
        starts[k] = total
        total += counts[k]
    # across the axis in 1/8 px (integers, as a sort key), grouped by bin; per bin a
    # histogram of them gives the median, the extent and any gap across the bin without a
    # sort (a bin's values span a strip's width, a few hundred eighths)
    q = np.empty(n, np.int64)
    q_lo = np.full(n_bins, np.iinfo(np.int64).max)
    q_hi = np.full(n_bins, -1)
    fill = starts.copy()
    for i in range(n):
        k = b[i]
        v = int((across[i] - low) * 8.0)
        q[fill[k]] = v
        fill[k] += 1
        q_lo[k] = min(q_lo[k], v)
        q_hi[k] = max(q_hi[k], v)
    have = np.flatnonzero(counts > 0)
    if not pieces and len(have) < n_bins:  # a connected blob covers every bin
        return False, np.empty(0, np.complex128), 0.0
    med = np.empty(len(have))
    extent = np.empty(len(have))
    largest_smaller = np.zeros(len(have), np.intp)
    gap = 8.0 * fold_gap_px
    hist = np.zeros(int((q_hi - np.minimum(q_lo, q_hi)).max()) + 1, np.intp)
    for h in range(len(have)):
        k = have[h]
        s, c, base = starts[k], counts[k], q_lo[k]
        span = q_hi[k] - base + 1
        for i in range(s, s + c):
            hist[q[i] - base] += 1
        # walk the values in order: the ranks (c - 1) // 2 and c // 2, and the gaps
        r1, r2 = (c - 1) // 2, c // 2
        v1 = v2 = base
        seen = 0
        prev = -1
        for v in range(span):
            m = hist[v]
            if m == 0:
                continue
            if prev >= 0 and v - prev > gap:  # two runs across this bin
                largest_smaller[h] = max(largest_smaller[h], min(seen, c - seen))
            if seen <= r1 < seen + m:
                v1 = v + base
            if seen <= r2 < seen + m:
                v2 = v + base
            seen += m
            prev = v
            hist[v] = 0
        med[h] = (0.5 * (v1 + v2) + 0.5) / 8.0 + low
        extent[h] = (q_hi[k] - base) / 8.0 + 1.0
    # two runs: the strip comes back over the axis, unless the smaller run is only a speck
    # joined to the strip at a corner pixel
    limit = fold_share * _median(counts[have].astype(np.float64))
    for h in range(len(have)):
        if largest_smaller[h] > limit:
            return False, np.empty(0, np.complex128), 0.0
    along = (np.arange(n_bins) + 0.5) * bin_px
    along[-1] = 0.5 * ((n_bins - 1) * bin_px + dist)  # the last bin is shorter
    curve = np.empty(n_bins, np.complex128)
    # gaps between pieces: straight across
    across_all = _interp_at_real(along, along[have], med) if len(have) < n_bins else med
    for k in range(n_bins):
        curve[k] = a + complex(along[k], across_all[k]) * u
    return True, curve, _median(extent)


@_jit
def _interp_at_real(x: Array, xp: Array, fp: Array) -> Array:
    """np.interp for increasing ``x`` and ``xp``."""
    out = np.empty(len(x))
    j = 0
    last = len(xp) - 1
    for i in range(len(x)):
        if x[i] <= xp[0]:
            out[i] = fp[0]
        elif x[i] >= xp[last]:
            out[i] = fp[last]
        else:
            while xp[j + 1] < x[i]:
                j += 1
            out[i] = fp[j] + (fp[j + 1] - fp[j]) * ((x[i] - xp[j]) / (xp[j + 1] - xp[j]))
    return out
