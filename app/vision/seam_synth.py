"""Synthetic seam masks with exact analytic centerlines, for tests and the path benchmark.

A seam is a curve ``c(x) = p0 + x*u + y(x)*n`` (a straight base line of direction ``u`` bowed
by a parabola and made wavy by a sine) with a width ``w(x)`` that varies along it. The strip is
the region within ``w/2`` of the curve, measured along the curve's normal; its ends taper as a
half ellipse so the strip's tip is the curve's end point (the truth runs tip to tip). Extras:
a squeeze-out bulge on one side near one end, a break (a gap in the strip, the truth runs
through it), loose blobs, and placements that leave the image so the border cuts the strip.

Rendering is by area coverage: the polygon is filled on a grid ``supersample`` times finer,
averaged back to pixels (cv2.INTER_AREA) and thresholded at 0.5, as a camera's mask would be.
Pixel coordinates follow calibration.camera: the centre of the top-left pixel is (0, 0).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


@dataclass(frozen=True)
class SynthSeam:
    """One rendered mask and its truth."""

    mask: NDArray[np.uint8]  # (H, W), 0 or 255
    centerline_px: Array  # (M, 2) [u, v], tip to tip, clipped to the image, 0.25 px spacing
    width_px: Array  # (M,) strip width at each truth point
    params: dict[str, float | bool] = field(default_factory=dict)


def _curve(
    length: float, bow: float, amp: float, wavelength: float, phase: float, step: float = 0.25
) -> tuple[Array, Array]:
    """Samples x along the base line and the lateral offset y(x)."""
    x = np.arange(0.0, length + step / 2, step)
    y = bow * 4.0 * x * (length - x) / length**2 + amp * np.sin(2 * np.pi * x / wavelength + phase)
    return x, y


def _normals(points: Array) -> tuple[Array, Array]:
    tangent = np.gradient(points, axis=0)
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    normal = np.stack([-tangent[:, 1], tangent[:, 0]], axis=1)
    return tangent, normal


def _fill(canvas: NDArray[np.uint8], polygon: Array, scale: int) -> None:
    """Fill a polygon given in pixel coordinates on a canvas ``scale`` times finer.

    skimage.draw.polygon sets exactly the fine pixels whose centres lie inside (cv2.fillPoly
    also sets every pixel the outline touches, which widens a strip by one fine pixel).
    """
    from skimage.draw import polygon as fill_polygon

    fine = (polygon + 0.5) * scale - 0.5
    rows, cols = fill_polygon(fine[:, 1], fine[:, 0], shape=canvas.shape)  # type: ignore[no-untyped-call]
    canvas[rows, cols] = 255


def render_strip(
    size: tuple[int, int],
    centerline: Array,
    width: Array,
    *,
    supersample: int = 6,
    extra_polygons: list[Array] | None = None,
    gaps: list[tuple[int, int]] | None = None,
) -> NDArray[np.uint8]:
    """Render a strip of per-point ``width`` around ``centerline`` (M, 2) as a binary mask.

    ``gaps`` lists index ranges [i0, i1) of the centerline left empty (breaks).
    """
    w_img, h_img = size
    canvas = np.zeros((h_img * supersample, w_img * supersample), np.uint8)
    _, normal = _normals(centerline)
    keep = np.ones(len(centerline), bool)
    for i0, i1 in gaps or []:
        keep[i0:i1] = False
    # Fill in runs of overlapping quads so a sharply varying width never self-intersects.
    runs = np.flatnonzero(np.diff(np.concatenate([[0], keep.astype(int), [0]])))
    for start, stop in zip(runs[::2], runs[1::2], strict=True):
        c = centerline[start:stop]
        h = (width[start:stop] / 2)[:, None] * normal[start:stop]
        left, right = c + h, c - h
        for j in range(0, len(c) - 1, 8):
            k = min(j + 9, len(c))
            quad = np.concatenate([left[j:k], right[j:k][::-1]])
            _fill(canvas, quad, supersample)
    for poly in extra_polygons or []:
        _fill(canvas, poly, supersample)
    cover = cv2.resize(canvas, (w_img, h_img), interpolation=cv2.INTER_AREA)
    return np.where(cover > 127.5, 255, 0).astype(np.uint8)


def _taper(x: Array, length: float, width: Array) -> Array:
    """Half-ellipse end caps: full width ``w/2`` from each end, zero at the tip."""
    half = width / 2
    dist = np.minimum(x, length - x)
    ratio = np.clip(1.0 - dist / np.maximum(half, 1e-9), 0.0, 1.0)
    out: Array = width * np.sqrt(1.0 - ratio**2)
    return out


def _ellipse(center: Array, axes: tuple[float, float], angle: float, n: int = 48) -> Array:
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    local = np.stack([axes[0] * np.cos(t), axes[1] * np.sin(t)], axis=1)
    c, s = np.cos(angle), np.sin(angle)
    out: Array = local @ np.array([[c, s], [-s, c]]) + center
    return out


def _clip_to_image(points: Array, width: Array, size: tuple[int, int]) -> tuple[Array, Array]:
    """The part of the truth inside the image rectangle [-0.5, W-0.5] x [-0.5, H-0.5]."""
    w_img, h_img = size
    inside = (
        (points[:, 0] >= -0.5)
        & (points[:, 0] <= w_img - 0.5)
        & (points[:, 1] >= -0.5)
        & (points[:, 1] <= h_img - 0.5)
    )
    idx = np.flatnonzero(inside)
    if idx.size == 0:
        return points[:0], width[:0]
    # the longest inside run (a curve can leave and re-enter; ours do not, but be safe)
    splits = np.flatnonzero(np.diff(idx) > 1)
    runs = np.split(idx, splits + 1)
    best = max(runs, key=len)
    return points[best], width[best]


def random_seam(
    rng: np.random.Generator,
    size: tuple[int, int] = (640, 480),
    *,
    squeeze_out: bool | None = None,
    breaks: bool | None = None,
    blobs: int | None = None,
    cut_by_border: bool | None = None,
    stuck_blobs: int | None = None,
    fin: bool | None = None,
    supersample: int = 6,
) -> SynthSeam:
    """A random seam mask: curved, wavy, any angle, width 7-20 px, with optional extras.

    Extras left ``None`` are drawn at random (each in about a quarter of the masks).
    ``stuck_blobs``: lumps of melt stuck to one side of the strip (their centre within the
    strip's edge zone, 2-8 px radius). ``fin``: at one end the strip widens on both sides
    and runs on past the truth's end (squeeze-out past a frame's outer corner: the truth
    stops at the corner, the mask does not). Their random draws come after all the others,
    so the other extras and the geometry of a seed are those it had without them.
    """
    w_img, h_img = size
    squeeze_out = bool(rng.random() < 0.25) if squeeze_out is None else squeeze_out
    breaks = bool(rng.random() < 0.15) if breaks is None else breaks
    blobs = int(rng.integers(0, 3)) if blobs is None and rng.random() < 0.3 else (blobs or 0)
    cut_by_border = bool(rng.random() < 0.2) if cut_by_border is None else cut_by_border

    length = float(rng.uniform(160, 420))
    angle = float(rng.uniform(-np.pi, np.pi))
    bow = float(rng.uniform(-0.12, 0.12) * length)
    amp = float(rng.uniform(0.0, 2.0))
    wavelength = float(rng.uniform(60, 200))
    phase = float(rng.uniform(0, 2 * np.pi))
    x, y = _curve(length, bow, amp, wavelength, phase)
    u = np.array([np.cos(angle), np.sin(angle)])
    n = np.array([-u[1], u[0]])
    local = x[:, None] * u + y[:, None] * n
    centre = np.array([w_img / 2, h_img / 2]) + rng.uniform(-40, 40, 2)
    if cut_by_border:
        # push the seam's middle towards the border along its direction so one end leaves
        centre = centre + u * float(rng.uniform(0.45, 0.7)) * max(w_img, h_img) * 0.5
    points = local - local.mean(axis=0) + centre

    w0 = float(rng.uniform(7.5, 18.0))
    w_var = float(rng.uniform(0.0, min(2.5, (20 - w0), (w0 - 7))))
    w_len, w_phase = float(rng.uniform(80, 300)), float(rng.uniform(0, 6))
    width = w0 + w_var * np.sin(2 * np.pi * x / w_len + w_phase)
    width = np.clip(width, 7.0, 20.0)

    extra: list[Array] = []
    if squeeze_out:
        # a bulge on one side, near one end (flash squeezed out past the strip)
        at_start = rng.random() < 0.5
        s_pos = float(rng.uniform(0.08, 0.2)) * length
        s_pos = s_pos if at_start else length - s_pos
        i = int(np.clip(np.searchsorted(x, s_pos), 1, len(x) - 2))
        tangent, normal = _normals(points)
        side = 1.0 if rng.random() < 0.5 else -1.0
        height = float(rng.uniform(2.5, 6.0))
        half_len = float(rng.uniform(8, 16))
        c = points[i] + side * normal[i] * (width[i] / 2)
        ang = np.arctan2(tangent[i, 1], tangent[i, 0])
        extra.append(_ellipse(c, (half_len, height), ang))
    gaps: list[tuple[int, int]] = []
    if breaks:
        gap = float(rng.uniform(4, 14))
        s_pos = float(rng.uniform(0.3, 0.7)) * length
        i0, i1 = np.searchsorted(x, [s_pos, s_pos + gap])
        gaps.append((int(i0), int(i1)))
    for _ in range(blobs):
        for _try in range(20):
            c = rng.uniform([20, 20], [w_img - 20, h_img - 20])
            if np.min(np.linalg.norm(points - c, axis=1)) > 40:
                break
        a, b = float(rng.uniform(3, 9)), float(rng.uniform(3, 9))
        extra.append(_ellipse(c, (a, b), float(rng.uniform(0, np.pi))))

    stuck_blobs = (
        int(rng.integers(1, 4))
        if stuck_blobs is None and rng.random() < 0.3
        else (stuck_blobs or 0)
    )
    fin = bool(rng.random() < 0.25) if fin is None else fin
    tangent, normal = _normals(points)
    for _ in range(stuck_blobs):
        i = int(rng.integers(len(x) // 10, len(x) - len(x) // 10))
        side = 1.0 if rng.random() < 0.5 else -1.0
        c = points[i] + side * normal[i] * (width[i] / 2) * float(rng.uniform(0.3, 1.1))
        r = float(rng.uniform(2.0, 8.0))
        extra.append(_ellipse(c, (r, r * float(rng.uniform(0.7, 1.0))), float(rng.uniform(0, 3))))
    truth_pts, truth_width = points, _taper(x, length, width)
    render_pts, render_x, render_w = points, x, width
    if fin:
        # the strip runs on past the start by ``fin_len`` (the same curve, continued) and
        # widens on both sides about the truth's start
        fin_len = float(rng.uniform(4.0, 18.0))
        bulge = float(rng.uniform(0.2, 0.8))
        sig = float(rng.uniform(6.0, 20.0))
        x_ext = np.arange(-fin_len, 0.0, 0.25)
        y_ext = bow * 4.0 * x_ext * (length - x_ext) / length**2 + amp * np.sin(
            2 * np.pi * x_ext / wavelength + phase
        )
        shift = points[0] - (x[0] * u + y[0] * n)
        ext = x_ext[:, None] * u + y_ext[:, None] * n + shift
        render_pts = np.concatenate([ext, points])
        render_x = np.concatenate([x_ext, x])
        w_ext = np.clip(w0 + w_var * np.sin(2 * np.pi * x_ext / w_len + w_phase), 7.0, 20.0)
        render_w = np.concatenate([w_ext, width]) * (
            1.0 + bulge * np.exp(-0.5 * (render_x / sig) ** 2)
        )
        truth_width = render_w[len(x_ext) :]
    width_shape = _taper(render_x - render_x[0], render_x[-1] - render_x[0], render_w)
    gaps = [(i0 + len(render_x) - len(x), i1 + len(render_x) - len(x)) for i0, i1 in gaps]
    mask = render_strip(
        size, render_pts, width_shape, supersample=supersample, extra_polygons=extra, gaps=gaps
    )
    if not fin:
        truth_width = width_shape
    truth, truth_w = _clip_to_image(truth_pts, truth_width, size)
    params: dict[str, float | bool] = {
        "length": length,
        "angle": angle,
        "bow": bow,
        "amp": amp,
        "width": w0,
        "squeeze_out": squeeze_out,
        "breaks": breaks,
        "blobs": float(blobs),
        "cut_by_border": cut_by_border,
        "stuck_blobs": float(stuck_blobs),
        "fin": fin,
    }
    return SynthSeam(mask=mask, centerline_px=truth, width_px=truth_w, params=params)


def _two_waves(rng: np.random.Generator, amp: float, lam: tuple[float, float], t: Array) -> Array:
    """A smooth random function of ``t``: two sines of random wavelength in ``lam``, whose
    amplitudes share ``amp``."""
    share = float(rng.uniform(0.3, 0.7))
    out = np.zeros_like(t)
    for a in (amp * share, amp * (1.0 - share)):
        out += a * np.sin(2 * np.pi * t / float(rng.uniform(*lam)) + float(rng.uniform(0, 6.3)))
    return out


def miter_seam(
    rng: np.random.Generator,
    size: tuple[int, int] = (640, 480),
    *,
    max_wave_mm: float = 0.4,
    max_width_change: float = 0.25,
    supersample: int = 6,
) -> SynthSeam:
    """A seam as the hidden wrist set of issue 3 describes it, and nothing more: a top-down
    close-up at 3.2-4.8 px/mm of the flash along a frame corner's miter, 2-5 mm wide, its
    width varying smoothly (by up to ``max_width_change`` of it) and its centre wavy (up to
    ``max_wave_mm``), both at wavelengths of 10-60 mm. The miter runs from the outer corner
    (the strip's tip, which the camera may or may not see) across the image; the camera
    looks at a point between the outer corner and the miter's middle, so the inner end is
    usually cut by the border. No blobs, breaks or squeeze-out (``random_seam`` has those).
    """
    w_img, h_img = size
    px_per_mm = float(rng.uniform(3.2, 4.8))
    miter_mm = float(rng.uniform(55.0, 100.0)) * np.sqrt(2.0)  # profile width x sqrt 2
    angle = float(rng.uniform(-np.pi, np.pi))
    u = np.array([np.cos(angle), np.sin(angle)])
    n = np.array([-u[1], u[0]])
    look_at = np.array([w_img / 2, h_img / 2]) + rng.uniform(-50, 50, 2)
    corner = look_at - u * float(rng.uniform(0.2, 0.5)) * miter_mm * px_per_mm
    t_mm = np.arange(0.0, miter_mm, 0.25 / px_per_mm)
    wave = _two_waves(rng, float(rng.uniform(0.0, max_wave_mm)), (10.0, 60.0), t_mm)
    w0 = float(rng.uniform(2.0, 5.0))
    change = _two_waves(rng, float(rng.uniform(0.0, max_width_change)) * w0, (10.0, 60.0), t_mm)
    width_mm = np.clip(w0 + change, 0.5 * w0, 1.5 * w0)
    points = corner + (t_mm[:, None] * u + wave[:, None] * n) * px_per_mm
    # only what the camera can see matters: the strip a few widths beyond the image
    margin = 8.0 * float(width_mm.max()) * px_per_mm
    near = (
        (points[:, 0] > -margin)
        & (points[:, 0] < w_img + margin)
        & (points[:, 1] > -margin)
        & (points[:, 1] < h_img + margin)
    )
    idx = np.flatnonzero(near)
    sl = slice(int(idx[0]), int(idx[-1]) + 1) if idx.size else slice(0, 0)
    x = (t_mm * px_per_mm)[sl]
    width = _taper(x, float(miter_mm * px_per_mm), (width_mm * px_per_mm)[sl])
    points = points[sl]
    mask = render_strip(size, points, width, supersample=supersample)
    truth, truth_w = _clip_to_image(points, width, size)
    params: dict[str, float | bool] = {
        "px_per_mm": px_per_mm,
        "angle": angle,
        "width_mm": w0,
        "corner_in_image": bool(0 <= corner[0] <= w_img - 1 and 0 <= corner[1] <= h_img - 1),
    }
    return SynthSeam(mask=mask, centerline_px=truth, width_px=truth_w, params=params)


def straight_seam(
    p0: tuple[float, float],
    p1: tuple[float, float],
    width: float,
    size: tuple[int, int] = (640, 480),
    supersample: int = 6,
) -> SynthSeam:
    """A straight strip from ``p0`` to ``p1`` (tips) of constant width, for golden tests."""
    a, b = np.asarray(p0, float), np.asarray(p1, float)
    length = float(np.linalg.norm(b - a))
    x = np.arange(0.0, length + 0.125, 0.25)
    points = a + (x / length)[:, None] * (b - a)
    w = _taper(x, length, np.full(len(x), float(width)))
    mask = render_strip(size, points, w, supersample=supersample)
    truth, truth_w = _clip_to_image(points, w, size)
    return SynthSeam(mask=mask, centerline_px=truth, width_px=truth_w, params={"width": width})


def arc_seam(
    center: tuple[float, float],
    radius: float,
    angles: tuple[float, float],
    width: float,
    size: tuple[int, int] = (640, 480),
    supersample: int = 6,
) -> SynthSeam:
    """A strip along a circular arc (angles in rad, tips at their ends) of constant width."""
    a0, a1 = angles
    length = abs(a1 - a0) * radius
    x = np.arange(0.0, length + 0.125, 0.25)
    ang = a0 + np.sign(a1 - a0) * x / radius
    points = np.asarray(center, float) + radius * np.stack([np.cos(ang), np.sin(ang)], axis=1)
    w = _taper(x, length, np.full(len(x), float(width)))
    mask = render_strip(size, points, w, supersample=supersample)
    truth, truth_w = _clip_to_image(points, w, size)
    return SynthSeam(mask=mask, centerline_px=truth, width_px=truth_w, params={"width": width})


def centerline_errors(path_px: Array, truth_px: Array, middle: float = 0.9) -> dict[str, float]:
    """Distances of the truth's middle ``middle`` fraction (by arc length) to the path.

    Returns mean, p95 and max of those distances in px, and the endpoint error: the larger of
    the two distances between the path's ends and the truth's ends (matched either way round).
    """
    seg = np.linalg.norm(np.diff(truth_px, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    lo, hi = (1 - middle) / 2 * s[-1], (1 + middle) / 2 * s[-1]
    q = truth_px[(s >= lo) & (s <= hi)]
    d = point_to_polyline(q, path_px)
    e1 = max(np.linalg.norm(path_px[0] - truth_px[0]), np.linalg.norm(path_px[-1] - truth_px[-1]))
    e2 = max(np.linalg.norm(path_px[0] - truth_px[-1]), np.linalg.norm(path_px[-1] - truth_px[0]))
    return {
        "mean": float(d.mean()),
        "p95": float(np.percentile(d, 95)),
        "max": float(d.max()),
        "endpoint": float(min(e1, e2)),
    }


def point_to_polyline(points: Array, polyline: Array) -> Array:
    """Distance of each point (P, 2) to the polyline (M, 2), exact (point-to-segment)."""
    a = polyline[:-1]
    ab = polyline[1:] - a
    ab2 = np.maximum((ab**2).sum(axis=1), 1e-18)
    out = np.empty(len(points))
    for i0 in range(0, len(points), 256):  # chunks keep memory at 256 x M
        p = points[i0 : i0 + 256, None, :]
        t = np.clip(((p - a) * ab).sum(axis=2) / ab2, 0.0, 1.0)
        closest = a + t[..., None] * ab
        out[i0 : i0 + 256] = np.sqrt(((p - closest) ** 2).sum(axis=2)).min(axis=1)
    return out
