"""A one-strip seam centerline by normal profiles: the fast path of seam_path.

``seam_path.strip_centerline`` pairs the outline's points across the strip, one refinement
round after another, with a robust width trend per round: accurate, but ~2,300 numpy calls a
mask. This module reaches the same centre in a fixed number of passes over the blob's
bounding-box crop, the per-pixel and per-station loops compiled (app.vision.profile_rounds,
numba): about a millisecond a wrist-camera mask, most of it OpenCV's contour tracing.

1. Ends: the farthest pair of the blob's pixels (convex hull, ``seam_ends.farthest_pair``)
   gives the strip's axis.
2. Coarse centerline: the pixels projected on that axis, binned every ``bin_px``; per bin the
   median of the across-axis coordinate (robust to blobs stuck on one side). A bin whose
   pixels fall into two runs across the axis means the strip folds back over the axis (a U
   or a hook): the projection cannot describe it, and ``None`` is returned so that the
   caller uses the outline method.
3. Refinement, twice: stations every ``station_px`` along the current curve, unit normals
   from its smoothed tangent; the lightly blurred mask sampled along every normal at
   ``step_px`` (bilinear), outwards on each side from the centre to the first 0.5 crossing,
   interpolated linearly (within three widths: a fan at an end is that wide). The centre is
   the midpoint of the two edges, except
   - where the width stands out above its running median and an edge stands out above its
     own running median more than the other (one side alone widens: a blob of melt stuck to
     the strip): that edge is cut back to its trend;
   - where one edge is no edge (the image border cuts the strip there, or no crossing within
     reach): the centre is half the width trend in from the other edge;
   - where both sides widen alike (squeeze-out fin at a corner) the midpoint stands;
   - over a fan at an end (the melt squeezed out at the frame's outer corner: the last
     20-80 px widen to two or three widths) the midpoint stands too, unless one side alone
     makes it: then each edge is judged against its trend from before the fan, measured
     from the straight continuation of the centres there, and the widening edge is cut back
     to what the other does (profile_rounds._hold_end_fans).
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

from app.vision.profile_rounds import RoundParams, coarse_curve, refine_centerline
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
    # profiles reach this many widths (and the margin) to each side: a fan at an end was
    # 25-47 px wide on 13-17 px strips (demo masks); one width missed its far edges, and
    # the centre went to one side
    reach: float = 3.0
    reach_margin_px: float = 3.0
    trend_px: float = 40.0  # running-median window of the width and of the midpoint
    trend_stride: int = 6  # the running median is taken every this many stations
    thread_trend_px: float = 120.0  # window of the width a thread is judged against
    bump_tol_px: float = 0.7  # width excess over its trend that counts as a bump
    bump_margin_px: float = 0.5  # in a bump, one edge may stand out this much more
    min_width_share: float = 0.5  # narrower than this share of the trend: a thread, dropped
    min_good_share: float = 0.5  # fewer stations with both edges: hand back (None)
    break_margin_widths: float = 0.5  # joined pieces: stations this near a break are bridged
    fan_max_px: float = 100.0  # a fan: stations from an end wider than the trend this far in
    fan_tol_px: float = 1.5  # ... by this (or a tenth of it), over less than fan_max_px,
    fan_min_excess: float = 0.25  # ... and at their widest by this share of it
    fan_side_excess: float = 2.0  # one side alone: an edge stands out this share of the width,
    fan_flat_share: float = 0.15  # the other by less than this share of what that one does


_DEFAULTS = FastOptions()


def _field(
    crop: NDArray[np.uint8], origin: tuple[int, int], size: tuple[int, int], sigma: float
) -> NDArray[np.float32]:
    """The blob's crop as float32, blurred; outside the image it is 0. As for the outline:
    the image edge is replicated for the blur, so a cut strip runs on straight to the edge,
    and the 0.5 crossing lies on the edge itself. The crop's outer ring is 0 (its margin is
    background, the blur reaches 3 px into it at the default sigma; set here for any sigma):
    profile_rounds' samples take the field as 0 beyond the crop."""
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
        field: NDArray[np.float32] = sub
    else:
        field = np.zeros(crop.shape, np.float32)
        field[sy0 - y0 : sy1 - y0, sx0 - x0 : sx1 - x0] = sub
    field[0], field[-1], field[:, 0], field[:, -1] = 0.0, 0.0, 0.0, 0.0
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
    pix: NDArray[np.int32],
    o: FastOptions,
    pieces: bool = False,
    hull: NDArray[np.int32] | None = None,
) -> tuple[CArray, float] | None:
    """Per-bin median across the end-to-end axis; None when the strip folds back over it.

    ``pix``: the blob's pixel centres (N, 2), row by row, as cv2.findNonZero gives them.
    Returns the coarse curve (complex, crop coordinates) and the bins' median extent across
    the axis (the strip's width over the cosine of its angle to the axis, plus a pixel).
    ``pieces``: the pixels of several pieces in line; bins in their gaps are interpolated."""
    a, far, dist = _ends(pix, hull)
    if dist < 2 * o.bin_px:
        return None
    ok, curve, extent = coarse_curve(
        pix, a, far, dist, o.bin_px, o.fold_gap_px, o.fold_share, pieces
    )
    return (curve, extent) if ok else None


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


def _pixels(crop: NDArray[np.uint8]) -> NDArray[np.int32]:
    """Pixel centres (N, 2) of a 0/1 crop, row by row."""
    out: NDArray[np.int32] = cv2.findNonZero(crop).reshape(-1, 2)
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


@lru_cache(maxsize=8)
def _round_params(o: FastOptions) -> RoundParams:
    return RoundParams(**{f: getattr(o, f) for f in RoundParams._fields})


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
    """Refinement rounds and tips from the coarse curve (crop coordinates), compiled
    (profile_rounds)."""
    field = _field(crop, origin, image_size, o.blur_sigma_px)
    curve, width = coarse
    b = _bounds(touches_border, origin, image_size)
    bounds = np.empty(0) if b is None else np.array(b, np.float64)
    ok, line, width = refine_centerline(
        field, curve, width, bounds, spacing_px, _round_params(o), pieces
    )
    if not ok:
        return None
    line = line + complex(*origin)
    out: Array = line.view(np.float64).reshape(-1, 2)
    return out, width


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
        info.append((comp, _axis(comp), complex(*comp.blob.centroid_px), _is_stub(comp, rules)))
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
    rules = rules or JoinRules()
    res = _joined_centerline(main, coarse, others, image_size, spacing_px, rules, o)
    if res is None and any(_is_stub(c, rules) for c in others):
        # A ragged stub (a notched or cracked blob in a break) can make the joined pieces
        # look folded across their axis, and then no piece would be joined at all: the path
        # would stop at the break and leave the rest of the seam to the leftover cuts. A
        # stub only has to say where the seam runs through its break: its convex hull does.
        hulls = [_filled_hull(c) if _is_stub(c, rules) else c for c in others]
        res = _joined_centerline(main, coarse, hulls, image_size, spacing_px, rules, o)
    return res


def _filled_hull(comp: Component) -> Component:
    """The blob with its crop filled to its convex hull."""
    pts = cv2.findNonZero(comp.crop)
    crop = np.zeros_like(comp.crop)
    cv2.fillConvexPoly(crop, cv2.convexHull(pts), 1)
    return Component(comp.blob, crop, comp.origin, comp.holes, None)


def _is_stub(comp: Component, rules: JoinRules) -> bool:
    b = comp.blob
    return b.elongation < rules.min_elongation or b.length_px < rules.min_length_px


def _joined_centerline(
    main: Component,
    coarse: tuple[CArray, float],
    others: list[Component],
    image_size: tuple[int, int],
    spacing_px: float,
    rules: JoinRules,
    o: FastOptions,
) -> FastSeam | None:
    """fast_seam_centerline's line through the main strip and the pieces of ``others`` that
    continue it; None where the joined pieces fold back over their axis."""
    joined, loose = _pick_pieces(main, coarse, others, rules, o.bin_px) if others else ([main], [])
    if len(joined) == 1:
        crop, origin = main.crop, main.origin
    else:
        crop, origin = _union(joined)
        coarse_joined = _coarse(_pixels(crop), o, pieces=True, hull=_crop_hull(joined, origin))
        if coarse_joined is None:
            return None
        coarse = coarse_joined
    touches = any(c.blob.touches_border for c in joined)
    res = _centerline(crop, origin, touches, image_size, coarse, spacing_px, o, len(joined) > 1)
    if res is None:
        return None
    return FastSeam(res[0], res[1], joined, loose)
