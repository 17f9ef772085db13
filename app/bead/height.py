"""Bead centre and height along the path, measured across the bead at every station.

At each station (every 0.5 mm along the chart path) the bead points within ±1.5 mm along the
path form a cross-section: lateral offset d across the path, height r above the fitted part
surface (along its normal). The bead's centre is the height-weighted mean of d (exact for a
symmetric profile, unlike the skeleton, which follows the mask's outline and so its noise);
its height is the crest of a parabola fitted to the points within 30 % of the half-width of
that centre — an average over a dozen or more points, where the maximum residual would be
biased upwards by about two noise σ. Both series are then smoothed along the path (weld
ripples and noise are shorter than the bead's real changes).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.ndimage import gaussian_filter1d, median_filter
from scipy.spatial import cKDTree

Array = NDArray[np.float64]

ALONG_M = 1.5e-3  # half-length of the slab of points measured at each station
CORE = 0.3  # the crest fit uses |d| < CORE * half-width


@dataclass(frozen=True)
class Profile:
    """Per-station measurements along a chart path (all metres)."""

    offset: Array  # lateral shift of the bead centre from the path, along the path's normal
    height: Array  # crest height above the part surface
    half_width: Array
    support: NDArray[np.int64]  # bead points in the slab (0: nothing measured there)


def tangents_2d(path: Array) -> Array:
    t = np.gradient(path, axis=0)
    n = np.linalg.norm(t, axis=1, keepdims=True)
    return t / np.maximum(n, 1e-12)


def _crest(d: Array, r: Array) -> float:
    """Crest of a parabola fitted to (d, r); the mean when too few points or no curvature."""
    if len(d) < 6:
        return float(np.mean(r)) if len(r) else float("nan")
    A = np.column_stack([np.ones_like(d), d, d * d])
    coef, *_ = np.linalg.lstsq(A, r, rcond=None)
    a0, a1, a2 = coef
    if a2 < -1e-9:
        dv = float(np.clip(-a1 / (2 * a2), d.min(), d.max()))
        return float(a0 + a1 * dv + a2 * dv * dv)
    return float(a0)


def measure_profile(path: Array, uv: Array, residual: Array, bead: NDArray[np.bool_]) -> Profile:
    """Centre offset, crest height and half-width at each station of ``path`` (chart, m).

    ``uv``, ``residual``: chart position and height of every (non-outlier) point; ``bead``:
    which of them are bead.
    """
    t = tangents_2d(path)
    nrm = np.column_stack([-t[:, 1], t[:, 0]])
    pts = uv[bead]
    res = residual[bead]
    tree = cKDTree(pts)
    reach = 9e-3
    k = len(path)
    offset = np.full(k, np.nan)
    height = np.full(k, np.nan)
    half = np.full(k, np.nan)
    support = np.zeros(k, dtype=np.int64)
    for i, nb in enumerate(tree.query_ball_point(path, r=reach)):
        if len(nb) < 4:
            continue
        q = pts[nb] - path[i]
        a = q @ t[i]
        d = q @ nrm[i]
        sel = np.abs(a) < ALONG_M
        if sel.sum() < 4:
            continue
        d, r = d[sel], res[nb][sel]
        w = np.clip(r, 0, None)
        if w.sum() <= 0:
            continue
        c = float((w * d).sum() / w.sum())
        hw = float(np.quantile(np.abs(d - c), 0.97))
        # A centre is only measured where the cross-section is whole: bead points on both
        # flanks (a scanner hole or the cloud's edge on one side would pull it sideways).
        left = int((d - c < -0.5 * hw).sum())
        right = int((d - c > 0.5 * hw).sum())
        whole = min(left, right) >= 3 and min(left, right) >= 0.25 * max(left, right)
        core = np.abs(d - c) < max(CORE * hw, 0.6e-3)
        if whole:
            offset[i] = c
            half[i] = hw
            height[i] = _crest(d[core] - c, r[core])
        support[i] = int(sel.sum())
    partial = _partial_sections(support, half)
    offset[partial] = height[partial] = half[partial] = np.nan
    return Profile(offset=offset, height=height, half_width=half, support=support)


PARTIAL_SUPPORT = 0.5  # a whole cross-section holds at least half the typical point count
PARTIAL_WIDTH = 0.7  # ... and spans at least 70 % of the bead's local half-width
WIDTH_WINDOW = 41  # stations (20 mm at 0.5 mm) over which the local half-width is taken


def _partial_sections(support: NDArray[np.int64], half: Array) -> NDArray[np.bool_]:
    """Stations whose cross-section is cut short: at the rim of a scanner hole or dropout.

    A section clipped by a hole still has points on both flanks of what is left, so the
    flank test passes, but its centre is pulled towards the remaining side and its crest fit
    sits on a flank (measured: a 7 mm hole across a saddle's bead gave one such station that
    dragged 15 mm of interpolated height 0.6 mm low). Such a section holds far fewer points
    than its neighbours and is narrower than the bead there; it is dropped and the gap is
    bridged from the whole sections on either side.
    """
    ok = np.isfinite(half)
    if ok.sum() < 3:
        return np.zeros(len(half), dtype=bool)
    few = support < PARTIAL_SUPPORT * float(np.median(support[ok]))
    local = median_filter(_fill(half), size=WIDTH_WINDOW, mode="nearest")
    narrow = half < PARTIAL_WIDTH * local
    return np.asarray(ok & (few | narrow), dtype=bool)


CAP_WHOLE = 0.9  # a station before the bead's rounded end spans >= 90 % of the local width
CAP_BACK = float(np.sqrt(1 - CAP_WHOLE**2))  # where that chord lies past the end, ÷ radius


def cap_trim(
    half: Array,
    support: NDArray[np.int64],
    step: float,
    capped: tuple[bool, bool] = (True, True),
) -> tuple[int, int]:
    """First and last station (inclusive) of the bead's centerline, its rounded ends cut off.

    A bead ends in a rounded cap: past the end of its centerline the cross-section is a
    chord of a half-disc, narrower the farther out, and its crest lower. The skeleton runs on
    into the cap (measured: up to 4.8 mm, its height 0.9 mm low there), so from each end the
    stations narrower than ``CAP_WHOLE`` of the local half-width r are dropped, and where
    that happened — a cap, not a bead running off the cloud's edge at full width — the
    centerline stops a further ``CAP_BACK`` r inwards, where the chord of CAP_WHOLE r lies.
    A narrow run longer than r is no round cap but a taper, kept whole; ``capped`` says for
    each end whether the part goes on beyond it (a bead crossing the cloud's edge obliquely
    narrows too, but is no cap). Cutting too little
    overstates the length and understates the height at the ends; cutting too much leaves
    1-3 mm of the ends to the lead-in and lead-out.
    """
    k = len(half)
    ok = np.isfinite(half)
    if ok.sum() < 3:
        return 0, k - 1
    # The local width at each end: the median over the first (last) 20 mm measured, taken
    # one-sided, so the cap's own narrow sections do not pull it down.
    idx = np.flatnonzero(ok)
    r_first = float(np.median(half[idx[:WIDTH_WINDOW]]))
    r_last = float(np.median(half[idx[-WIDTH_WINDOW:]]))
    first_ok = np.flatnonzero(ok & (half >= CAP_WHOLE * r_first))
    last_ok = np.flatnonzero(ok & (half >= CAP_WHOLE * r_last))
    if len(first_ok) == 0 or len(last_ok) == 0:
        return 0, k - 1
    first, last = int(first_ok[0]), int(last_ok[-1])
    if last - first < 2:
        return 0, k - 1
    measured = np.flatnonzero(support > 0)
    if len(measured) == 0:
        return 0, k - 1
    m0, m1 = int(measured[0]), int(measured[-1])
    # The narrow run of a round cap reaches at most one radius past the centerline's end; a
    # longer one is a bead tapering over centimetres (the real scans: 10-28 mm were cut when
    # this was not told apart), which is bead to grind: it is kept whole.
    lo, hi = m0, m1
    if capped[0] and 2 <= first - m0 <= round(r_first / step):
        lo = first + int(round(CAP_BACK * r_first / step))
    if capped[1] and 2 <= m1 - last <= round(r_last / step):
        hi = last - int(round(CAP_BACK * r_last / step))
    if hi - lo < 2:
        return m0, m1
    return lo, hi


def _fill(x: Array) -> Array:
    ok = np.isfinite(x)
    if not ok.any():
        return np.zeros_like(x)
    idx = np.arange(len(x))
    return np.interp(idx, idx[ok], x[ok])


def smooth_series(x: Array, step: float, sigma_m: float = 2e-3) -> Array:
    """Fill gaps, drop spikes (median over 2.5 mm), smooth (Gaussian σ ``sigma_m``)."""
    y = _fill(x)
    size = max(3, int(round(2.5e-3 / step)) | 1)
    y = median_filter(y, size=size, mode="nearest")
    return np.asarray(gaussian_filter1d(y, sigma=max(sigma_m / step, 0.5), mode="nearest"))


def grinding_layers(height: Array, max_cut_m: float = 0.5e-3) -> list[Array]:
    """Per-pass TCP offset above the part surface for multi-pass grinding, top down.

    The bead's highest point sets the number of passes, ``ceil(max / max_cut)``; pass k
    leaves ``max(h - k * cut, 0)`` of the bead, so every pass removes at most ``max_cut`` and
    the last one runs on the part surface.
    """
    hmax = float(np.max(height)) if len(height) else 0.0
    n = max(1, int(np.ceil(hmax / max_cut_m - 1e-9)))
    cut = hmax / n if hmax > 0 else 0.0
    return [np.clip(height - k * cut, 0, None) for k in range(1, n + 1)]
