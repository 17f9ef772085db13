"""Fixed-camera corner locator: the window frame's outer corner and seam direction.

The stages are the thesis' (undistort → median-based Canny → Hough → k-means on direction →
intersections → back-projection), each made robust:

1. **Undistort + rectify** in one remap to a metric top view of the plane z = Z (the profile's
   top face) at 2 mm per pixel, from the image downscaled by 2 (the coarse stage). There the
   top face has its true shape: outer edges at 90°, the seam at 45°, the width in millimetres.
   Gradients are colour gradients (per pixel the channel with the largest one): a neutral
   anthracite frame on a brown table has hardly any luminance edge.
2. **Canny** with thresholds (1 ± 0.33)·M, M half the median gradient of the pixels standing
   above the noise (the thesis takes the image's median intensity, which tracks brightness,
   not edge contrast).
3. **Hough** (ρ–θ) with each edge pixel voting only near its own gradient direction, so wall
   bands, shadows and slotted tables do not make fans of false lines; at most 10 lines per 6°
   of direction; each line refit by least squares to its edge pixels.
4. **k-means on direction** in the doubled-angle embedding (cos 2θ, sin 2θ), which has no 0/π
   wrap; candidate edge pairs come from families 90° apart.
5. **Hypotheses and geometry**: every pair of near-perpendicular lines × the four quadrants at
   their intersection is a candidate corner, scored by: edge support along the two outer rays
   and its absence beyond the vertex (an outer edge ends at the corner, a table line does
   not); parallel inner edges at one common profile width in 58–122 mm; the seam along the
   45° diagonal and no seam behind the vertex or past the inner vertex; the side walls (a wall
   facing the camera shows as a band outside the edge whose bottom line, on the table, sits
   where the homothety about the camera's nadir puts it, D·Z/C_z outside; a candidate that is
   itself such a wall bottom has the real edge that far inside it); the strips just inside
   both edges having the top face's colour and the strips outside differing (a groove has the
   same colour on both sides). A near-equal runner-up elsewhere lowers the confidence.
6. **Full resolution**: across each outer edge the median colour profile (±24 px) shows every
   step; the top face's edge is the outermost step with top-face colour inside and something
   else outside (wall bottoms, shadows and table lines have wall, shadow or table inside), and
   the wall prediction picks the top edge over a wall bottom of similar colour. Then the step
   is located to sub-pixel along each normal (cubic interpolation, parabola on the derivative
   of the colour projected on top-minus-outside), the points are undistorted and a robust
   least-squares line is fitted. The chosen step must rise towards the top face's colour,
   and it is no groove: past a groove's width outside it the top face's colour must not
   return (unless that dark line is as wide as the wall predicted there). A weak top edge
   a wall band inside a wall bottom counts only with a flat wall of its own colour between
   the two steps (not the ramp of one blurred step, nor a groove's dip). Both members must
   show the same top-face colour up to a lighting gain (gloss and grain direction make one
   member's top face tens of per cent darker; a shadowed table beside it differs in hue
   too). A step far weaker than the strongest one (a table fading into the top face's
   brightness beside a sharp groove) is kept only if it passes these tests with flat colour
   just inside it, and is not weak against the strongest top-face step. The best five
   hypotheses are tried in turn; one whose first edge fails is dropped before its second is
   fitted; one that refines to a corner far from its own coarse vertex gives way to a later
   one that refines to the same corner from near it.
7. **Intersection and back-projection**: the two lines' intersection (undistorted pixels) is
   distorted back to ``corner_px`` and back-projected onto z = Z; the seam direction is the
   bisector of the two edge directions on the plane, pointing into the frame.

No corner rather than a wrong one: the confidence is a product of named factors (edge support,
inner edges, edge fit, top-face colour, right angle, coarse/fine agreement, runner-up margin);
below 0.35 :class:`NothingFoundError` names the weakest. The runner-up margin counts only
rivals that are corners themselves: a close runner-up elsewhere is refined too, and lowers
the confidence only if both its edges are top-face edges and its corner lies elsewhere.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from app.errors import InputError, NothingFoundError
from app.vision.corner_topview import TopView, top_view
from app.vision.lines import (
    Line2,
    angle_difference,
    cluster_directions,
    fit_line_robust,
    intersect,
    oriented_hough,
    subpixel_edges_along_normals,
)
from calibration.camera import CameraModel, back_project_to_plane

Array = NDArray[np.float64]

COARSE_RES_M = 0.002  # top-view pixel size in the coarse stage
SOURCE_SCALE = 2.0  # the coarse top view samples the image downscaled by this factor
WIDTH_RANGE_M = (0.058, 0.122)  # profile widths searched (catalogue 60-120 mm plus margin)
RAY_LENGTH_M = 0.20  # how far along each member edge support is measured
VERTEX_GAP_M = 0.010  # skip this much next to the vertex (weld fin, bevel rounding)
END_LENGTH_M = 0.040  # beyond the vertex an outer edge must be absent over this length
MAX_LINES = 48  # Hough lines kept ...
PER_DIRECTION = 10  # ... at most this many within any 6° of direction
MAX_HYPOTHESES = 30  # candidates kept after the vectorised first cut ...
MAX_SCORED = 12  # ... of which this many get the expensive terms
MAX_REFINE = 5  # hypotheses tried at full resolution before giving up
ANGLE_TOL_DEG = 6.0  # |angle between outer edges - 90°| allowed in the top view
MIN_CONFIDENCE = 0.35
COARSE_FINE_M = 0.012  # the refined corner this close to its coarse vertex: full agreement
RIVAL_MARGIN = 0.5  # a runner-up this far below the best does not lower the confidence
MAX_RIVALS = 2  # close runners-up refined to see whether they are corners at all
STEP_SEARCH_PX = 24.0  # the top-face step is searched this far either side of the coarse edge
# the top face must differ from what lies outside its edge by this much (grey levels, BGR
# distance of median profiles). Not less: the top face beside a groove, lit a little
# differently, differs by ~8 (a 40 mm wrong corner at 8); anthracite on a grey table (~11)
# is then not found
MIN_STEP = 12.0
GROOVE_MAX_M = 0.0025  # decorative grooves on the top face are at most this wide
WALL_BAND_MAX_M = 0.02  # widest wall band seen beside an edge (~D*Z/C_z at the view's edge)
MEMBER_GAIN = 1.5  # the members' top faces may differ in brightness up to this factor ...
HUE_TOL = 6.0  # ... when their colours agree to this (+ 4 %) after the gain (grey levels)
# ... or when one is the other plus at most this much white (a specular highlight: 33 grey
# levels seen between the two members of one glossy wood corner, sim seed 31)
HIGHLIGHT_MAX = 48.0
# the top face's brightness may change by this factor between its edge and the middle of
# the member (~30 mm), at one hue: point lights 1.2-2.6 m up and up to 1.2 m aside change
# the irradiance by up to ~4 % over that (1/r^2 and the incidence angle); 1.04 seen on sim
# corners where a low-contrast table (~25 grey levels) left that change above the 35 % of
# the contrast allowed for the top face's colour. Not more: a wall band of the top face's
# hue, 13-20 % darker, would pass for top face
FACE_GAIN = 1.08
MAX_OFF_COLOUR = 0.0035  # in the top face's first 55 mm, no other colour wider than a groove
# weights of the hypothesis score terms (edge supports are in [0, 1])
INNER_W = 0.8
SEAM_W = 0.5
SEAM_OUT_W = 0.8
END_W = 0.8
WALL_W = 0.5
MATERIAL_W = 0.6
STEP_W = 0.4
OUTSIDE_W = 0.8


@dataclass(frozen=True)
class CornerResult:
    """A located corner. Pixels are in the original (distorted) image; lengths in metres."""

    corner_px: Array  # (2,)
    corner_base_m: Array  # (3,)
    seam_direction_base: Array  # (2,) unit, from the outer corner into the frame
    confidence: float
    profile_width_m: float
    # polylines in distorted pixels for drawing: "edge_a", "edge_b", "inner_a", "inner_b", "seam"
    lines_px: dict[str, Array] = field(default_factory=dict)
    timings_ms: dict[str, float] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        return {
            "corner_px": [round(float(x), 3) for x in self.corner_px],
            "corner_base_m": [round(float(x), 6) for x in self.corner_base_m],
            "seam_direction_base": [round(float(x), 6) for x in self.seam_direction_base],
            "confidence": round(float(self.confidence), 3),
            "profile_width_m": round(float(self.profile_width_m), 4),
        }


@dataclass
class _Hypothesis:
    vertex: Array  # top-view px
    d1: Array  # unit, along member 1 into the frame (top-view px)
    d2: Array
    len1: float  # usable ray lengths (px)
    len2: float
    outer: float = 0.0
    end: float = 0.0
    inner: float = 0.0
    width_px: float = 0.0
    seam: float = 0.0
    walls: float = 0.0
    seam_out: float = 0.0  # seam-like support where no seam may be (behind V, past the inner V)
    material: float = 0.0  # 0 = the strips inside both outer edges look like the top face
    step: float = 0.0  # intensity step across the outer edges (small for a groove)
    outside: float = 0.0  # a profile-wide band of parallel edges outside (an inner vertex)
    sign1: float = 0.0  # sign of dI along +inward normal on the outer edges
    sign2: float = 0.0
    score: float = 0.0


# --------------------------------------------------------------------------------------------
# input checks


def _bgr_checked(image: NDArray[np.uint8], camera: CameraModel) -> NDArray[np.uint8]:
    if image is None or not isinstance(image, np.ndarray) or image.size == 0:
        raise InputError("image: expected a non-empty 8-bit image, got nothing")
    if image.dtype != np.uint8:
        raise InputError(f"image: expected 8-bit pixels, got {image.dtype}")
    h, w = image.shape[:2]
    if (w, h) != (camera.width, camera.height):
        raise InputError(
            f"image: expected {camera.width}x{camera.height} (the camera file's size), got {w}x{h}"
        )
    if camera.base_from_camera is None:
        raise InputError(f"camera '{camera.name}': expected base_from_camera (a fixed camera)")
    if image.ndim == 2:
        out: NDArray[np.uint8] = cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
        return out
    if image.ndim == 3 and image.shape[2] == 3:
        return image
    if image.ndim == 3 and image.shape[2] == 4:
        out = cv2.cvtColor(image, cv2.COLOR_BGRA2BGR)
        return out
    raise InputError(f"image: expected gray, BGR or BGRA, got shape {image.shape}")


# --------------------------------------------------------------------------------------------
# coarse stage helpers


class _Gradients:
    """Gradient field of the coarse top view, with edge-support lookups."""

    def __init__(self, top: NDArray[np.uint8], valid: NDArray[np.bool_]) -> None:
        # Colour gradient: per pixel the channel with the largest gradient. A neutral
        # anthracite frame on a brown table has almost no luminance edge but a clear one in
        # the blue channel.
        f = top.astype(np.float32)
        self.top = f  # (h, w, 3)
        gx3 = cv2.Sobel(f, cv2.CV_32F, 1, 0, ksize=3) / 8.0
        gy3 = cv2.Sobel(f, cv2.CV_32F, 0, 1, ksize=3) / 8.0
        m3 = gx3 * gx3 + gy3 * gy3
        pick = np.argmax(m3, axis=2)[..., None]
        self.gx = np.take_along_axis(gx3, pick, axis=2)[..., 0]
        self.gy = np.take_along_axis(gy3, pick, axis=2)[..., 0]
        self.mag = cv2.magnitude(self.gx, self.gy)
        self.valid = cv2.erode(valid.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
        self.h, self.w = top.shape[:2]
        m = self.mag[self.valid]
        noise = float(np.median(m)) if m.size else 1.0
        strong = m[m > 4.0 * noise + 0.5]
        self.noise = noise
        self.median_strong = float(np.median(strong)) if strong.size else 4.0 * noise + 2.0
        # The unit of "full support": an edge of this strength counts 1. Tied to the noise so
        # faint but real edges (anthracite on a dark table) still count.
        self.unit = float(np.clip(0.5 * self.median_strong, 3.0 * noise + 1.5, 12.0))
        v = self.valid.copy()
        v[[0, -1], :] = False
        v[:, [0, -1]] = False
        self.valid = v
        self._valid_flat = v.ravel()
        self._gx_flat = np.where(v, self.gx, 0.0).ravel()
        self._gy_flat = np.where(v, self.gy, 0.0).ravel()
        # gradient within ~32° of the normal: |g·n| > 0.85 |g|
        self._mag85_flat = np.where(v, 0.85 * self.mag, np.inf).ravel()

    def support(
        self, pts: Array, normal: Array, tol: int = 1, signed: bool = False
    ) -> tuple[Array, Array]:
        """Edge support in [0, 1] (or signed in [-1, 1]) at points (..., 2) for edges whose
        normal is ``normal`` (2,) or (..., 2); the best of offsets -tol..tol px along the
        normal. Returns (values, valid mask). Nearest-pixel look-ups on flat arrays: this is
        the coarse stage's inner loop."""
        n = np.broadcast_to(np.asarray(normal, dtype=np.float64), pts.shape)
        nx, ny = n[..., 0], n[..., 1]
        px_, py_ = pts[..., 0], pts[..., 1]
        best = np.zeros(pts.shape[:-1])
        best_dot = np.zeros(pts.shape[:-1])
        ok = np.zeros(pts.shape[:-1], dtype=bool)
        for k in range(-tol, tol + 1):
            c = np.clip(np.floor(px_ + k * nx + 0.5), 0, self.w - 1).astype(np.intp)
            r = np.clip(np.floor(py_ + k * ny + 0.5), 0, self.h - 1).astype(np.intp)
            idx = r * self.w + c
            # gradients are zeroed outside the valid region (and on the view's border, where
            # clipped look-ups land), so no separate validity test is needed here
            dot = self._gx_flat[idx] * nx + self._gy_flat[idx] * ny
            adot = np.abs(dot)
            val = np.where(adot > self._mag85_flat[idx], adot, 0.0)
            better = val > best
            best = np.maximum(val, best)
            best_dot = np.where(better, dot, best_dot)
            if k == 0:
                ok = self._valid_flat[idx]
        best = np.minimum(best / self.unit, 1.0)
        if signed:
            return np.sign(best_dot) * best, ok
        return best, ok


def _canny_thresholds(grad: _Gradients) -> tuple[float, float]:
    m = 0.5 * grad.median_strong
    return 0.67 * m, 1.33 * m


def _diverse(peaks: list[tuple[Line2, int]]) -> list[Line2]:
    """The strongest lines, at most PER_DIRECTION of them within any 6° of direction: a
    slotted table or a ruler gives dozens of long parallel lines that would otherwise crowd
    out the frame's shorter edges."""
    count: dict[int, int] = {}
    out: list[Line2] = []
    for ln, _ in peaks:
        b = int(np.degrees(ln.angle) // 6.0) % 30
        if count.get(b, 0) >= PER_DIRECTION:
            continue
        count[b] = count.get(b, 0) + 1
        out.append(ln)
        if len(out) >= MAX_LINES:
            break
    return out


def _refit_to_edges(lines: list[Line2], edge_pts: Array) -> list[Line2]:
    """Least-squares refit of each Hough line to the edge pixels within 1.5 px of it."""
    out = []
    for ln in lines:
        d = np.abs(ln.signed_distance(edge_pts))
        near = edge_pts[d < 1.5]
        if len(near) < 10:
            out.append(ln)
            continue
        fitted, _ = fit_line_robust(near, threshold=1.5, iterations=2)
        if angle_difference(fitted.angle, ln.angle) < np.deg2rad(2.0):
            out.append(fitted)
        else:
            out.append(ln)
    return out


def _ray_length(grad: _Gradients, start: Array, d: Array, max_len: float) -> float:
    """How far from ``start`` along ``d`` the top view stays valid (px)."""
    t = np.arange(0.0, max_len, 1.0)
    p = start + t[:, None] * d
    c = np.rint(p[:, 0]).astype(int)
    r = np.rint(p[:, 1]).astype(int)
    inside = (c >= 0) & (c < grad.w) & (r >= 0) & (r < grad.h)
    inside[inside] &= grad.valid[r[inside], c[inside]]
    bad = np.flatnonzero(~inside)
    return float(t[bad[0]]) if bad.size else float(max_len)


def _mean_support(
    grad: _Gradients, start: Array, d: Array, normal: Array, t0: float, t1: float, tol: int = 1
) -> tuple[float, float, int]:
    """Mean support and mean signed support over the ray segment [t0, t1] (px)."""
    if t1 <= t0:
        return 0.0, 0.0, 0
    t = np.arange(t0, t1, 1.0)
    p = start + t[:, None] * d
    s, ok = grad.support(p, normal, tol=tol, signed=True)
    if not np.any(ok):
        return 0.0, 0.0, 0
    return float(np.mean(np.abs(s[ok]))), float(np.mean(s[ok])), int(ok.sum())


def _score_inner(grad: _Gradients, hyp: _Hypothesis, px: float) -> None:
    """Best common profile width: support of both parallel inner edges, vectorised over w."""
    widths = np.arange(WIDTH_RANGE_M[0] / px, WIDTH_RANGE_M[1] / px, 1.0)
    gap = VERTEX_GAP_M / px
    vals = np.zeros(len(widths))
    for d_along, d_across, length in ((hyp.d1, hyp.d2, hyp.len1), (hyp.d2, hyp.d1, hyp.len2)):
        t = np.arange(0.0, length, 3.0)
        # the inner edge starts at the inner vertex (t = w along the member)
        pts = (
            hyp.vertex
            + widths[:, None, None] * d_across
            + (widths[:, None, None] + gap + t[None, :, None]) * d_along
        )
        s, ok = grad.support(pts, d_across, tol=1)
        counts = ok.sum(axis=1)
        mean = np.where(counts > 8, (s * ok).sum(axis=1) / np.maximum(counts, 1), 0.0)
        vals += 0.5 * mean
    j = int(np.argmax(vals))
    hyp.inner = float(vals[j])
    hyp.width_px = float(widths[j])


def _score_seam(grad: _Gradients, hyp: _Hypothesis, px: float) -> None:
    ds = hyp.d1 + hyp.d2
    ds /= np.linalg.norm(ds)
    nrm = np.array([-ds[1], ds[0]])
    length = hyp.width_px * np.sqrt(2.0)
    s, _, count = _mean_support(grad, hyp.vertex, ds, nrm, 0.004 / px, length - 0.004 / px, tol=2)
    hyp.seam = s if count > 5 else 0.0


def _strip_median(
    grad: _Gradients, hyp: _Hypothesis, member: int, t0: float, t1: float, u0: float, u1: float
) -> Array:
    """Median top-view colour (BGR) over the strip t in [t0, t1) along member ``member`` and
    u in [u0, u1) across it (u > 0 into the profile); NaN when nothing valid is there."""
    d_along, n_in = (hyp.d1, hyp.d2) if member == 1 else (hyp.d2, hyp.d1)
    t = np.arange(t0, t1, 3.0)
    u = np.arange(u0, u1 + 1e-9, 1.0 if u1 - u0 < 6 else 2.0)
    if t.size == 0 or u.size == 0:
        return np.full(3, np.nan)
    p = hyp.vertex + t[:, None, None] * d_along + u[None, :, None] * n_in
    c = np.rint(p[..., 0]).astype(np.int64)
    r = np.rint(p[..., 1]).astype(np.int64)
    ok = (c >= 0) & (c < grad.w) & (r >= 0) & (r < grad.h)
    c, r = np.clip(c, 0, grad.w - 1), np.clip(r, 0, grad.h - 1)
    ok &= grad.valid[r, c]
    if ok.sum() < 6:
        return np.full(3, np.nan)
    out: Array = np.median(grad.top[r[ok], c[ok]], axis=0)
    return out


def _gain_residual(a: Array, b: Array) -> float | None:
    """|a - g·b| for the best gain g in [1/MEMBER_GAIN, MEMBER_GAIN] when that leaves only a
    few grey levels (HUE_TOL + 4 %): the same hue under other lighting; else None."""
    bb = float(b @ b)
    if bb < 1e-9:
        return None
    g = float(np.clip(a @ b / bb, 1.0 / MEMBER_GAIN, MEMBER_GAIN))
    residual = float(np.linalg.norm(a - g * b))
    return residual if residual <= HUE_TOL + 0.04 * float(np.sqrt(bb)) else None


def _shade_distance(a: Array, ref: Array) -> float:
    """|a - g·ref| for the best gain g: how far ``a`` is from the top face's colour ``ref``
    when the face is lit unevenly across its width; infinite when that gain is outside
    [1/FACE_GAIN, FACE_GAIN] (darker or brighter than the lighting explains: a wall, a
    shadow)."""
    rr = float(ref @ ref)
    if rr < 1e-9:
        return float(np.linalg.norm(a - ref))
    g = float(a @ ref / rr)
    if not 1.0 / FACE_GAIN <= g <= FACE_GAIN:
        return float("inf")
    return float(np.linalg.norm(a - g * ref))


def _longest_off_run(profile: Array, offsets: Array, start: float, ref: Array, tol: float) -> float:
    """Longest run (px) of the profile from ``start`` inward whose colour is more than ``tol``
    from the top face's (up to its shading)."""
    m = offsets >= start
    if not np.any(m):
        return 0.0
    rr = max(float(ref @ ref), 1e-9)
    seg = profile[m]
    g = np.clip(seg @ ref / rr, 1.0 / FACE_GAIN, FACE_GAIN)
    off = np.linalg.norm(seg - g[:, None] * ref, axis=1) > tol
    if not off.any():
        return 0.0
    edges = np.diff(np.concatenate([[0], off.astype(np.int8), [0]]))
    runs = np.flatnonzero(edges == -1) - np.flatnonzero(edges == 1)
    return float(runs.max()) * float(offsets[1] - offsets[0])


def _highlight_residual(a: Array, b: Array) -> float | None:
    """|a - (g·b + s·white)| for the best gain g in [1/MEMBER_GAIN, MEMBER_GAIN] and white
    s in [0, HIGHLIGHT_MAX] when that leaves only a few grey levels (HUE_TOL + 4 %): ``a``
    is ``b`` under a specular highlight, which adds the light's colour and so desaturates;
    else None. A neutral ``b`` gives None: the gain alone already matches any grey."""
    one = np.ones(3)
    bb, b1, a1 = float(b @ b), float(b @ one), float(a @ one)
    det = 3.0 * bb - b1 * b1
    if det < 1e-6 * max(bb, 1.0):
        return None
    s = float(np.clip((bb * a1 - b1 * float(a @ b)) / det, 0.0, HIGHLIGHT_MAX))
    g = float(np.clip((a - s) @ b / bb, 1.0 / MEMBER_GAIN, MEMBER_GAIN))
    residual = float(np.linalg.norm(a - g * b - s))
    return residual if residual <= HUE_TOL + 0.04 * float(np.sqrt(bb)) else None


def _colour_difference(a: Array, b: Array) -> float:
    """How differently two top-face colours (BGR) look, allowing for lighting.

    The two members of one frame are one material, but their top faces can differ in
    brightness by tens of per cent (grain direction, light falloff over their lengths) and
    one can carry a specular highlight (brighter and paler): for the same hue up to a gain,
    or up to a gain and a highlight, the residual counts, otherwise the plain distance (a
    shadowed table or another material beside a "member" differs in hue).
    """
    plain = float(np.linalg.norm(a - b))
    fits = [_gain_residual(a, b), _highlight_residual(a, b), _highlight_residual(b, a)]
    residuals = [r for r in fits if r is not None]
    return min([plain, *residuals])


def _score_material(grad: _Gradients, hyp: _Hypothesis, px: float) -> None:
    """The strips just inside both outer edges must be top-face material (like the middle
    of the band, and like each other); the strips just outside must differ (a real step, not
    a groove). Measured past the inner vertex, where each member is alone."""
    w = hyp.width_px
    gap = VERTEX_GAP_M / px
    vals = []
    for m, length in ((1, hyp.len1), (2, hyp.len2)):
        t0, t1 = w + gap, max(length, w + gap + 10)
        inside = _strip_median(grad, hyp, m, t0, t1, 1.5, 3.0)
        outside = _strip_median(grad, hyp, m, t0, t1, -3.0, -1.5)
        ref = _strip_median(grad, hyp, m, t0, t1, 4.0, w - 4.0)
        vals.append((inside, outside, ref))
    arr = np.array(vals)
    if not np.all(np.isfinite(arr)):
        hyp.material, hyp.step = 1.0, 0.0
        return
    (i1, o1, r1), (i2, o2, r2) = arr

    def dist(a: Array, b: Array) -> float:
        return float(np.linalg.norm(a - b))

    scale = max(0.5 * (dist(r1, o1) + dist(r2, o2)), 8.0)
    # the two members may be lit differently (gloss, grain direction): compare up to a gain
    across = _colour_difference(r1, r2)
    hyp.material = float(min((dist(i1, r1) + dist(i2, r2) + across) / scale, 2.0))
    hyp.step = float(min(min(dist(i1, o1), dist(i2, o2)) / (4.0 * grad.noise + 6.0), 1.0))


def _score_seam_out(grad: _Gradients, view: TopView, hyp: _Hypothesis, px: float) -> None:
    """Seam-like support behind the vertex and past the inner vertex: a flash strip never
    runs there. Behind the vertex the first stretch is skipped where the walls' vertical
    corner edge may show (it points at the nadir, at most D·Z/C_z long)."""
    ds = hyp.d1 + hyp.d2
    ds /= np.linalg.norm(ds)
    nrm = np.array([-ds[1], ds[0]])
    corner_edge = float(np.linalg.norm(view.nadir_view() - hyp.vertex)) * view.table_shift()
    t0 = max(0.005 / px, corner_edge + 0.003 / px)
    back, _, cb = _mean_support(grad, hyp.vertex, -ds, nrm, t0, t0 + 0.035 / px, tol=2)
    vi = hyp.vertex + hyp.width_px * (hyp.d1 + hyp.d2)
    past, _, cp = _mean_support(grad, vi, ds, nrm, 0.005 / px, 0.04 / px, tol=2)
    hyp.seam_out = max(back if cb > 5 else 0.0, past if cp > 5 else 0.0)


def _score_walls(grad: _Gradients, view: TopView, hyp: _Hypothesis, px: float) -> None:
    """Side walls that face the camera: reward the predicted wall-bottom line outside each
    outer edge, penalise a top edge predicted inside the candidate (then it is a wall bottom)."""
    nadir = view.nadir_view()
    k = view.table_shift()
    gap = VERTEX_GAP_M / px
    total = 0.0
    for d_along, n_in, length in ((hyp.d1, hyp.d2, hyp.len1), (hyp.d2, hyp.d1, hyp.len2)):
        dist = float((nadir - hyp.vertex) @ (-n_in))  # nadir on the outer side: > 0
        if dist <= 0:
            continue
        fwd = dist * k  # wall band width outside a true top edge
        bwd = dist * k / (1.0 - k)  # where the top edge would be, were this a wall bottom
        if fwd < 1.5:
            continue
        t0, t1 = gap + fwd, min(length, gap + 0.12 / px)
        f, _, cf = _mean_support(grad, hyp.vertex - fwd * n_in, d_along, n_in, t0, t1)
        b, _, cb = _mean_support(grad, hyp.vertex + bwd * n_in, d_along, n_in, gap + bwd, t1)
        total += (f if cf > 5 else 0.0) - (b if cb > 5 else 0.0)
    hyp.walls = total


class _Profiles:
    """Edge support sampled once along every Hough line across the whole view, as prefix
    sums, so the support of any ray segment on any line is two look-ups (thousands of
    candidate corners are scored that way)."""

    def __init__(self, lines: list[Line2], grad: _Gradients) -> None:
        self.normals = np.stack([ln.normal for ln in lines])
        self.dirs = np.stack([ln.direction for ln in lines])
        offsets = np.array([ln.offset for ln in lines])
        centre = np.array([grad.w / 2.0, grad.h / 2.0])
        self.half = int(np.hypot(grad.w, grad.h) / 2) + 2
        t = np.arange(-self.half, self.half + 1, dtype=np.float64)
        self.feet = centre - (self.normals @ centre - offsets)[:, None] * self.normals
        pts = self.feet[:, None, :] + t[None, :, None] * self.dirs[:, None, :]
        s, ok = grad.support(pts, self.normals[:, None, :], tol=1, signed=True)
        s = np.where(ok, s, 0.0)
        zeros = np.zeros((len(lines), 1))
        self.c_abs = np.concatenate([zeros, np.cumsum(np.abs(s), axis=1)], axis=1)
        self.c_sig = np.concatenate([zeros, np.cumsum(s, axis=1)], axis=1)
        self.c_ok = np.concatenate([zeros, np.cumsum(ok, axis=1)], axis=1)
        m = t.size
        idx = np.arange(m)
        self.next_bad = np.minimum.accumulate(np.where(~ok, idx, m)[:, ::-1], axis=1)[:, ::-1]
        self.prev_bad = np.maximum.accumulate(np.where(~ok, idx, -1), axis=1)

    def index(self, line: NDArray[np.int64], point: Array) -> Array:
        """Position of points (n, 2) along their lines, in samples from the profile start."""
        out: Array = np.einsum("ij,ij->i", point - self.feet[line], self.dirs[line]) + self.half
        return out

    def mean(self, line: NDArray[np.int64], a: Array, b: Array) -> tuple[Array, Array, Array]:
        """(mean |support|, mean signed support, valid count) over sample ranges [a, b)."""
        top = self.c_abs.shape[1] - 1
        ia = np.clip(np.ceil(a), 0, top).astype(np.int64)
        ib = np.clip(np.ceil(b), 0, top).astype(np.int64)
        ib = np.maximum(ib, ia)
        cnt = self.c_ok[line, ib] - self.c_ok[line, ia]
        den = np.maximum(cnt, 1.0)
        return (
            (self.c_abs[line, ib] - self.c_abs[line, ia]) / den,
            (self.c_sig[line, ib] - self.c_sig[line, ia]) / den,
            cnt,
        )


def _inner_from_lines(
    prof: _Profiles,
    angles: Array,
    V: Array,
    d1: Array,
    d2: Array,
    ii: NDArray[np.int64],
    jj: NDArray[np.int64],
    l1: Array,
    l2: Array,
    px: float,
    side: float = 1.0,
) -> tuple[Array, Array]:
    """Inner-edge support from the Hough lines: for each candidate and member, every line
    parallel to the outer edge at a profile width inside it, supported from the inner vertex
    on; both members must agree on the width (bins of 2 px). Returns (support, width px).
    With ``side`` = -1 the same search runs outside the edges: a real outer corner has no
    profile-wide band of parallel edges outside it, the inner vertex of a frame does. Seen
    at the bottoms of the inner walls that face the camera (the opening's table corner), the
    outer edges lie up to a wall band further out: outside, widths reach WALL_BAND_MAX_M more.
    """
    w_hi = WIDTH_RANGE_M[1] + (WALL_BAND_MAX_M if side < 0 else 0.0)
    nb = int(np.ceil((w_hi - WIDTH_RANGE_M[0]) / px / 2.0))
    w_lo = WIDTH_RANGE_M[0] / px
    gap = VERTEX_GAP_M / px
    per_member = []
    offs = np.einsum("ij,ij->i", prof.normals, prof.feet)
    parallel = angle_difference(angles[:, None], angles[None, :]) < np.deg2rad(3.0)
    for outer_line, d_along, n_in, length in ((ii, d1, side * d2, l1), (jj, d2, side * d1, l2)):
        best = np.zeros((len(V), nb))
        m, k = np.nonzero(parallel[outer_line])  # (candidate, parallel line) pairs
        nk = prof.normals[k]
        den = np.einsum("ij,ij->i", n_in[m], nk)
        with np.errstate(divide="ignore", invalid="ignore"):
            w = (offs[k] - np.einsum("ij,ij->i", V[m], nk)) / den
        w = np.where(np.isfinite(w), w, -1.0)
        b = np.floor((w - w_lo) / 2.0).astype(np.int64)
        ok = (np.abs(den) > 0.9) & (b >= 0) & (b < nb) & (length[m] > w + gap + 10)
        m, k, w, b = m[ok], k[ok], w[ok], b[ok]
        if m.size:
            start = V[m] + w[:, None] * n_in[m] + (w[:, None] + gap) * d_along[m]
            t = prof.index(k, start)
            sgn = np.sign(np.einsum("ij,ij->i", d_along[m], prof.dirs[k]))
            span = length[m] - w - gap
            lo_t = np.where(sgn > 0, t, t - span)
            hi_t = np.where(sgn > 0, t + span, t)
            sup, _, cnt = prof.mean(k, lo_t, hi_t)
            np.maximum.at(best, (m, b), np.where(cnt > 8, sup, 0.0))
        # tolerate neighbouring bins (a width on a bin boundary)
        spread = best.copy()
        spread[:, 1:] = np.maximum(spread[:, 1:], best[:, :-1])
        spread[:, :-1] = np.maximum(spread[:, :-1], best[:, 1:])
        per_member.append((best, spread))
    (b1, s1), (b2, s2) = per_member
    combo = 0.5 * (np.maximum(b1 + s2, s1 + b2))
    j = np.argmax(combo, axis=1)
    rows = np.arange(len(V))
    return combo[rows, j], w_lo + 2.0 * j + 1.0


def _candidates(lines: list[Line2], grad: _Gradients, px: float) -> list[_Hypothesis]:
    """Every near-perpendicular pair of lines × the four quadrants at their intersection,
    scored (vectorised) on the outer-edge terms; the best few are returned."""
    if len(lines) < 2:
        return []
    angles = np.array([ln.angle for ln in lines])
    labels, centres = cluster_directions(angles, np.ones(len(lines)), k=min(6, len(lines)))
    tol = np.deg2rad(ANGLE_TOL_DEG)
    ii, jj = np.triu_indices(len(lines), 1)
    # families 90° apart (k-means on direction), then the pair itself within tolerance
    fam = angle_difference(centres[labels[ii]], centres[labels[jj]])
    pair = angle_difference(angles[ii], angles[jj])
    keep = (np.abs(fam - np.pi / 2) < tol + np.deg2rad(6.0)) & (np.abs(pair - np.pi / 2) < tol)
    ii, jj = ii[keep], jj[keep]
    if ii.size == 0:
        return []
    prof = _Profiles(lines, grad)
    N = prof.normals
    offs = np.array([ln.offset for ln in lines])
    A = np.stack([N[ii], N[jj]], axis=1)
    rhs = np.stack([offs[ii], offs[jj]], axis=1)
    V = np.linalg.solve(A, rhs[..., None])[..., 0]
    c = np.rint(V[:, 0]).astype(np.int64)
    r = np.rint(V[:, 1]).astype(np.int64)
    inside = (c >= 0) & (c < grad.w) & (r >= 0) & (r < grad.h)
    inside[inside] &= grad.valid[r[inside], c[inside]]
    ii, jj, V = ii[inside], jj[inside], V[inside]
    if ii.size == 0:
        return []
    ti = prof.index(ii, V)
    tj = prof.index(jj, V)
    gap = VERTEX_GAP_M / px
    end = END_LENGTH_M / px
    max_len = RAY_LENGTH_M / px
    out: list[_Hypothesis] = []
    terms = []
    for s1 in (1.0, -1.0):
        for s2 in (1.0, -1.0):
            per_edge = []
            for line, t, s, other, so in ((ii, ti, s1, jj, s2), (jj, tj, s2, ii, s1)):
                it = np.clip(np.rint(t).astype(np.int64), 0, prof.next_bad.shape[1] - 1)
                if s > 0:
                    length = np.minimum(prof.next_bad[line, it] - t, max_len)
                    sup, sig, _ = prof.mean(line, t + gap, t + length)
                    e, _, ec = prof.mean(line, t - end, t - gap)
                else:
                    length = np.minimum(t - prof.prev_bad[line, it], max_len)
                    sup, sig, _ = prof.mean(line, t - length, t - gap)
                    e, _, ec = prof.mean(line, t + gap, t + end)
                # signed support is along the line's normal; make it along the inward normal
                inward = so * np.einsum("ij,ij->i", N[line], prof.dirs[other])
                per_edge.append((length, sup, np.where(ec > 5, e, 0.0), np.sign(sig * inward)))
            (l1, a1, e1, g1), (l2, a2, e2, g2) = per_edge
            outer = 0.6 * np.minimum(a1, a2) + 0.2 * (a1 + a2)
            endv = np.maximum(e1, e2)
            d1 = s1 * prof.dirs[ii]
            d2 = s2 * prof.dirs[jj]
            inner, width = _inner_from_lines(prof, angles, V, d1, d2, ii, jj, l1, l2, px)
            outside, _ = _inner_from_lines(prof, angles, V, d1, d2, ii, jj, l1, l2, px, -1.0)
            score = outer + INNER_W * inner - END_W * endv - OUTSIDE_W * outside
            ok = np.minimum(l1, l2) >= 0.06 / px
            score = np.where(ok, score, -9.0)
            terms.append((s1, s2, l1, l2, outer, endv, g1, g2, inner, width, outside, score))
    flat = np.concatenate([t[-1] for t in terms])
    order = np.argsort(-flat)
    n = len(ii)
    for q in order:
        if flat[q] <= -9 or len(out) >= MAX_HYPOTHESES:
            break
        k, m = divmod(int(q), n)
        s1, s2, l1, l2, outer, endv, g1, g2, inner, width, outside, _ = terms[k]
        d1 = s1 * prof.dirs[ii[m]]
        d2 = s2 * prof.dirs[jj[m]]
        # one hypothesis per place and orientation (near-duplicate Hough lines)
        if any(
            np.linalg.norm(h.vertex - V[m]) < 3.0 and (h.d1 + h.d2) @ (d1 + d2) > 1.8 for h in out
        ):
            continue
        out.append(
            _Hypothesis(
                vertex=V[m].copy(),
                d1=d1,
                d2=d2,
                len1=float(l1[m]),
                len2=float(l2[m]),
                outer=float(outer[m]),
                end=float(endv[m]),
                inner=float(inner[m]),
                width_px=float(width[m]),
                sign1=float(g1[m]),
                sign2=float(g2[m]),
                outside=float(outside[m]),
            )
        )
    return out


def _coarse(
    bgr: NDArray[np.uint8], camera: CameraModel, plane_z: float
) -> tuple[list[_Hypothesis], TopView, _Gradients]:
    view = top_view(camera, plane_z, COARSE_RES_M, SOURCE_SCALE)
    small = cv2.resize(
        bgr,
        (int(round(camera.width / SOURCE_SCALE)), int(round(camera.height / SOURCE_SCALE))),
        interpolation=cv2.INTER_AREA,
    )
    top = cv2.GaussianBlur(view.render(small), (3, 3), 0)
    grad = _Gradients(top, view.valid)
    lo, hi = _canny_thresholds(grad)
    dx = np.clip(np.rint(8.0 * grad.gx), -32767, 32767).astype(np.int16)
    dy = np.clip(np.rint(8.0 * grad.gy), -32767, 32767).astype(np.int16)
    edges = cv2.Canny(dx, dy, 8.0 * lo, 8.0 * hi, L2gradient=True)
    edges[~grad.valid] = 0
    px = view.res
    lines = _diverse(oriented_hough(edges, grad.gx, grad.gy, int(0.05 / px), 6 * MAX_LINES))
    rows, cols = np.nonzero(edges)
    edge_pts = np.stack([cols, rows], axis=1).astype(np.float64)
    lines = _refit_to_edges(lines, edge_pts)
    # the cheap outer-edge terms on every candidate, then the full score on the best few
    hyps = _candidates(lines, grad, px)
    centre = view.base_to_view(
        back_project_to_plane(
            camera,
            np.array([[(camera.width - 1) / 2, (camera.height - 1) / 2]]),
            camera.base_from_camera,
            plane_z,
        )[0, :2]
    )
    hyps.sort(
        key=lambda h: h.outer + INNER_W * h.inner - END_W * h.end - OUTSIDE_W * h.outside,
        reverse=True,
    )
    hyps = hyps[:MAX_SCORED]
    for h in hyps:
        if h.inner < 0.9:  # an inner edge may be too weak to be a Hough line: sample it
            inner_lines, width_lines = h.inner, h.width_px
            _score_inner(grad, h, px)
            if inner_lines >= h.inner:
                h.inner, h.width_px = inner_lines, width_lines
        _score_seam(grad, h, px)
        _score_walls(grad, view, h, px)
        _score_material(grad, h, px)
        _score_seam_out(grad, view, h, px)
        off_centre = max(0.0, float(np.linalg.norm(h.vertex - centre)) * px - 0.22)
        h.score = (
            h.outer
            + INNER_W * h.inner
            + SEAM_W * h.seam
            - SEAM_OUT_W * h.seam_out
            - END_W * h.end
            + WALL_W * h.walls
            - MATERIAL_W * h.material
            + STEP_W * h.step
            - OUTSIDE_W * h.outside
            - 2.0 * off_centre
        )
    hyps.sort(key=lambda h: h.score, reverse=True)
    return hyps, view, grad


# --------------------------------------------------------------------------------------------
# full-resolution refinement


def _edge_channel(
    bgr: NDArray[np.uint8], uv: Array, colour_dir: Array, margin: int = 16
) -> tuple[NDArray[np.float32], Array]:
    """The image around the samples ``uv`` projected onto ``colour_dir`` (the inside minus
    outside colour of the edge, so the step is largest and rises inward) and smoothed
    (σ = 1 px). Returns (ROI image, ROI origin [u0, v0])."""
    h, w = bgr.shape[:2]
    u0 = int(max(np.floor(uv[:, 0].min()) - margin, 0))
    v0 = int(max(np.floor(uv[:, 1].min()) - margin, 0))
    u1 = int(min(np.ceil(uv[:, 0].max()) + margin, w))
    v1 = int(min(np.ceil(uv[:, 1].max()) + margin, h))
    roi = bgr[v0:v1, u0:u1].astype(np.float32)
    proj = cv2.transform(roi, colour_dir.reshape(1, 3).astype(np.float32))
    out: NDArray[np.float32] = cv2.GaussianBlur(proj, (0, 0), 1.0)
    return out, np.array([u0, v0], dtype=np.float64)


@dataclass
class _EdgeFit:
    line: Line2  # in undistorted pixels
    points: Array  # inlier edge points (undistorted px)
    inlier_fraction: float
    matched: bool  # the chosen step has top-face colour inside it
    shift_px: float  # where the chosen step lies from the coarse edge (+ inward)
    top_colour: Array  # median colour of the top face beside this edge (BGR)
    contrast: float  # |top colour - colour outside the edge|
    off_colour: float  # longest stretch inside the edge that is not top-face colour (m)


def _cross_profiles(
    bgr_f: NDArray[np.float32], uv: Array, nrm: Array, offsets: Array
) -> NDArray[np.float32]:
    """Colour along the normals: (n samples, m offsets, 3)."""
    coords = uv[:, None, :] + offsets[None, :, None] * nrm[:, None, :]
    out: NDArray[np.float32] = cv2.remap(
        bgr_f,
        coords[..., 0].astype(np.float32),
        coords[..., 1].astype(np.float32),
        cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_REPLICATE,
    )
    return out


def _choose_step(
    profile: Array,
    offsets: Array,
    ref: Array,
    band_px: float,
    groove_px: float = 0.0,
    search_px: float = STEP_SEARCH_PX,
) -> tuple[float, Array, bool, float]:
    """Pick the top-face edge among the intensity steps of the median cross-profile.

    Steps are local maxima of the colour derivative. The top edge is the outermost step
    whose inside looks like the top face (``ref``) and whose outside does not; a wall
    bottom, a shadow edge or a table line outside it has wall, shadow or table inside.
    When a wall band of ``band_px`` is predicted, a matching step that far inside the
    chosen one is the real top edge (the chosen one was the wall bottom).
    A groove is a thin line in the top face: its outer flank has a dark line outside, but
    past ``groove_px`` (the widest groove, blur included) the top face's colour returns; an
    outer edge has table, wall or shadow there. Steps are searched within ``search_px`` of
    the coarse edge; ``offsets`` may reach further, for the colours beyond them.
    Returns (offset px, outside colour, matched, the lowest offset at which the step may be
    located: the middle of the wall band when the top edge was found inside a wall bottom,
    whose stronger step must not capture the weak one's sub-pixel search).
    """
    step = offsets[1] - offsets[0]
    rise_d = (profile[2:] - profile[:-2]) / (2 * step)  # colour derivative (per px)
    d = np.linalg.norm(rise_d, axis=1)
    pos = offsets[1:-1]
    d = np.where(np.abs(pos) <= search_px, d, 0.0)
    rise_d = np.where(np.abs(pos)[:, None] <= search_px, rise_d, 0.0)
    peak = (d >= np.roll(d, 1)) & (d >= np.roll(d, -1))
    peak[[0, -1]] = False
    peak &= np.abs(pos) < search_px
    # Ramps (soft shadows, vignetting) make weak maxima: a step well below the strongest one
    # is none, unless it is a top-face edge in its own right. A groove's sharp dark line or a
    # shadow's edge can be ten times stronger than a real outer edge whose table fades into
    # the top face's brightness, and must not hide it (the groove would then be the only
    # step left, and the corner lost). So a weak step counts if it passes the top-face tests
    # below (flat colour just inside it, as every step must have), and it is not weak
    # against the strongest top-face step.
    floor = max(0.28 * float(d.max()), 1.0)
    cand = np.flatnonzero(peak & (d > 1.0))
    if cand.size == 0:
        return 0.0, profile[0], False, -np.inf
    # one blurred edge can show two maxima; keep the strongest within 3 px
    order = cand[np.argsort(-d[cand])]
    kept: list[int] = []
    for j in order:
        if all(abs(pos[j] - pos[q]) >= 3.0 for q in kept):
            kept.append(int(j))
    cand = np.array(sorted(kept))

    def colour(lo: float, hi: float) -> Array:
        m = (offsets >= lo) & (offsets <= hi)
        out: Array = np.median(profile[m], axis=0) if np.any(m) else profile[0]
        return out

    matched = []
    for j in cand:
        p = float(pos[j])
        inside = colour(p + 2.0, p + 5.0)
        outside = colour(p - 5.0, p - 2.0)
        contrast = float(np.linalg.norm(ref - outside))
        # top-face colour inside: near ``ref``, or near it up to the face's uneven lighting
        # while the outside is not (on a low-contrast table that lighting is a large part of
        # the contrast)
        near = float(np.linalg.norm(inside - ref)) < 0.35 * contrast
        apart = min(contrast, _shade_distance(outside, ref))
        shaded = _shade_distance(inside, ref) < 0.35 * apart
        ok = contrast > MIN_STEP and (near or shaded)
        # the step itself must rise towards the top face's colour (a table-to-shadow step
        # just outside a narrow wall has top-face colour a few px inside it too)
        rise = colour(p + 0.5, p + 1.5) - colour(p - 1.5, p - 0.5)
        ok = ok and float(rise @ (ref - outside)) > 0.0
        if ok and groove_px > 0.0:
            # the top face again past the dark line: near its colour (against the dip's
            # depth) and of its hue (a penumbra on the table can be as bright, not as red) ...
            far = colour(p - groove_px - 4.0, p - groove_px)
            near_ref = float(np.linalg.norm(far - ref)) < 0.35 * contrast
            groove = near_ref and _gain_residual(far, ref) is not None
            # ... unless the line is as wide as the wall predicted there (a wall band, and a
            # table of nearly the top face's colour beyond it)
            if groove and band_px >= 2.0:
                out = np.flatnonzero(
                    peak & (d > floor) & (pos < p - 1.0) & (pos > p - groove_px - 4.0)
                )
                width = p - float(pos[out[-1]]) if out.size else np.inf
                groove = abs(width - band_px) > max(1.5, 0.35 * band_px)
            ok = not groove
        if ok:
            # the foot of a stronger rise into the top face's colour (a wall band or a
            # penumbra narrower than the inside window, a ramp's own maximum) has that rise
            # just inside it, which can pass for top-face colour: the top edge is the last
            # rise. The far flank of a dark line at the edge (a bevel) rises the other way.
            within = rise_d[(pos > p) & (pos <= p + 5.0)] @ (ref - outside) / contrast
            ok = within.size == 0 or float(within.max()) <= d[j]
        if ok and groove_px > 0.0:
            # the top face stays its colour inwards but for grooves: a cast shadow beside a
            # dark wall band can have the top face's colour, the wall inside it does not
            tol = max(0.35 * contrast, 12.0)
            ok = _longest_off_run(profile, offsets, p + 2.0, ref, tol) <= groove_px
        if ok:
            matched.append((p, outside, float(d[j])))
    if matched:
        strongest = max(m[2] for m in matched)
        matched = [m for m in matched if m[2] > 0.28 * strongest]
    if not matched:
        strong = cand[d[cand] > floor]
        if strong.size == 0:
            return 0.0, profile[0], False, -np.inf
        j = strong[np.argmin(np.abs(pos[strong]))]
        p = float(pos[j])
        return p, colour(p - 5.0, p - 2.0), False, -np.inf
    p, outside, _ = matched[0]  # outermost
    if band_px > 4.0:
        # a visible wall: its top edge lies band_px inside its bottom, often as a weak step
        # (wall and top face of one foil differ only by shading)
        tol = max(1.5, 0.35 * band_px)
        # a step above the profile's own texture (wood grain and noise make many tiny maxima)
        texture = max(2.0, 2.0 * float(np.median(d)))
        near = np.flatnonzero(peak & (np.abs(pos - (p + band_px)) < tol) & (d > texture))
        if near.size:
            j = int(near[np.argmax(d[near])])
            q = float(pos[j])
            # two steps, not one step's ramp (a bevel, blur): between them the colour is
            # flat, its derivative well below the second step's
            between = (pos > p + 1.5) & (pos < q - 1.5)
            flat = bool(np.any(between)) and float(d[between].min()) < 0.5 * float(d[j])
            inside = colour(q + 2.0, q + 5.0)
            # the wall fills the band between the two steps: its median colour there, clear
            # of the ramp of the step at p (else a strong top-face step blurred over 2-3 px
            # passes for a wall band, and a groove's dip just outside q for a wall)
            wall = colour(p + 2.0, q - 1.5) if q - p >= 4.0 else ref
            contrast = float(np.linalg.norm(ref - wall))
            if flat and contrast > 8.0 and float(np.linalg.norm(inside - ref)) < 0.5 * contrast:
                return q, wall, True, 0.5 * (p + q)
    return p, outside, True, -np.inf


def _refine_edge(
    bgr: NDArray[np.uint8],
    bgr_f: NDArray[np.float32],
    camera: CameraModel,
    view: TopView,
    vertex_b: Array,
    d_b: Array,
    n_in_b: Array,
    length_m: float,
    width_m: float,
    band_m: float,
) -> _EdgeFit | None:
    """Fit one outer edge in undistorted pixels from sub-pixel steps along its normals.

    ``vertex_b``, ``d_b`` (along the member) and ``n_in_b`` (inward) are base-plane xy from
    the coarse stage; ``band_m`` is the predicted wall band outside the edge. The median
    cross-profile decides which nearby step is the top face's edge; then each sample's step
    is located to sub-pixel and a robust line is fitted.
    """
    z = view.plane_z
    t = np.arange(VERTEX_GAP_M, length_m, 0.0015)
    if len(t) < 10:
        return None
    pts_b = vertex_b + t[:, None] * d_b
    base = np.column_stack([pts_b, np.full(len(t), z)])
    ahead = np.column_stack([pts_b + 0.001 * n_in_b, np.full(len(t), z)])
    mid = np.column_stack([pts_b + 0.35 * width_m * n_in_b, np.full(len(t), z)])
    uv = camera.project_base(base)
    uv_in = camera.project_base(ahead)
    uv_mid = camera.project_base(mid)
    nrm = uv_in - uv
    scale = np.linalg.norm(nrm, axis=1)  # px per mm across the edge
    nrm = nrm / scale[:, None]
    margin = 30
    inside = (
        (uv[:, 0] > margin)
        & (uv[:, 1] > margin)
        & (uv[:, 0] < camera.width - 1 - margin)
        & (uv[:, 1] < camera.height - 1 - margin)
    )
    uv, nrm, scale, uv_mid = uv[inside], nrm[inside], scale[inside], uv_mid[inside]
    if len(uv) < 10:
        return None
    band_px = float(np.median(band_m * 1e3 * scale))
    groove_px = GROOVE_MAX_M * 1e3 * float(np.median(scale)) + 2.0
    reach = STEP_SEARCH_PX + groove_px + 5.0
    offsets = np.arange(-reach, reach + 1e-9, 0.5)
    prof = np.median(_cross_profiles(bgr_f, uv, nrm, offsets), axis=0).astype(np.float64)
    # top-face colour: a band around 0.25-0.45 of the width inside (a groove is narrower)
    ref_off = np.arange(-0.1 * width_m, 0.1 * width_m + 1e-9, 0.02 * width_m) * 1e3
    ref_s = _cross_profiles(bgr_f, uv_mid, nrm, ref_off * float(np.median(scale))).reshape(-1, 3)
    ref = np.median(ref_s, axis=0).astype(np.float64)
    shift, outside, matched, floor = _choose_step(prof, offsets, ref, band_px, groove_px)
    contrast = float(np.linalg.norm(ref - outside))
    # The top face is one colour from the edge inward (grooves are a few mm at most): a wall
    # band or a shadow inside the chosen step means the step was not the top face's edge.
    band_px_in = min(0.8 * width_m, 0.055) * 1e3 * float(np.median(scale))
    inner_off = np.arange(shift + 3.0, shift + band_px_in, 1.0)
    if inner_off.size > 5:
        p_in = np.median(_cross_profiles(bgr_f, uv, nrm, inner_off), axis=0)
        off = np.linalg.norm(p_in - ref, axis=1) > max(0.35 * contrast, 12.0)
        # longest run of other colour, in mm: grooves are thin, wall bands and shadows wide
        runs = np.diff(np.flatnonzero(np.diff(np.concatenate([[0], off.astype(int), [0]]))))
        longest = float(runs[::2].max()) if off.any() else 0.0
        off_colour = longest / (1e3 * float(np.median(scale)))
    else:
        off_colour = 1.0
    cdir = ref - outside
    if np.linalg.norm(cdir) < 1e-3:
        return None
    cdir = cdir / np.linalg.norm(cdir)
    chan, origin = _edge_channel(bgr, uv, cdir, margin=30)
    lo, hi = max(shift - 2.5, floor), shift + 2.5
    line = None
    for _ in range(2):
        edge, _, _ = subpixel_edges_along_normals(
            chan, uv - origin, nrm, lo, hi, step=0.5, sign=1.0, min_strength=1.0
        )
        if len(edge) < 10:
            return None
        und = camera.undistort_pixels(edge + origin)
        line, inl = fit_line_robust(und, threshold=1.0)
        frac = float(inl.mean()) * len(edge) / len(uv)
        # second pass: re-centre the samples on the fitted line, narrower window
        foot = np.array([line.foot(p) for p in camera.undistort_pixels(uv)])
        uv = camera.distort_pixels(foot)
        lo, hi = -1.5, 1.5
    assert line is not None
    return _EdgeFit(line, und[inl], frac, matched, shift, ref, contrast, off_colour)


@dataclass
class _Refined:
    fits: list[_EdgeFit]
    corner_px: Array
    corner_base: Array
    dirs: list[Array]  # unit base-plane directions along the two members, into the frame


def _refine_hypothesis(
    bgr: NDArray[np.uint8],
    bgr_f: NDArray[np.float32],
    camera: CameraModel,
    view: TopView,
    h: _Hypothesis,
    plane_z: float,
) -> _Refined | None:
    """Both outer edges at full resolution, their intersection and directions on the plane."""
    px = view.res
    v_b = view.view_to_base(h.vertex)
    d1_b = _dir_to_base(view, h.d1)
    d2_b = _dir_to_base(view, h.d2)
    nadir = view.camera_centre[:2]
    k = view.table_shift()
    fits = []
    for d_b, n_b, length in ((d1_b, d2_b, h.len1 * px), (d2_b, d1_b, h.len2 * px)):
        band = max(float((nadir - v_b) @ (-n_b)), 0.0) * k
        fit = _refine_edge(bgr, bgr_f, camera, view, v_b, d_b, n_b, length, h.width_px * px, band)
        if fit is None or not fit.matched:  # not a top-face edge: no need to fit the other
            return None
        fits.append(fit)
    if max(fits[0].off_colour, fits[1].off_colour) > MAX_OFF_COLOUR:
        return None
    # one top face: both members must show the same colour beside their edges
    differ = _colour_difference(fits[0].top_colour, fits[1].top_colour)
    if differ > max(0.5 * max(fits[0].contrast, fits[1].contrast), 15.0):
        return None
    v_und = intersect(fits[0].line, fits[1].line)
    if v_und is None:
        return None
    corner_px = camera.distort_pixels(v_und[None])[0]
    T = camera.base_from_camera
    assert T is not None
    corner_base = back_project_to_plane(camera, corner_px[None], T, plane_z)[0]
    dirs = []
    for fit, d_guess in ((fits[0], d1_b), (fits[1], d2_b)):
        p0 = v_und + 40.0 * fit.line.direction
        p1 = v_und - 40.0 * fit.line.direction
        q = back_project_to_plane(camera, camera.distort_pixels(np.stack([p0, p1])), T, plane_z)
        d = q[0, :2] - q[1, :2]
        d /= np.linalg.norm(d)
        dirs.append(d if d @ d_guess > 0 else -d)
    return _Refined(fits, corner_px, corner_base, dirs)


def _runner_up_margin(
    bgr: NDArray[np.uint8],
    bgr_f: NDArray[np.float32],
    camera: CameraModel,
    view: TopView,
    hyps: list[_Hypothesis],
    best: _Hypothesis,
    refined: _Refined,
    plane_z: float,
) -> float:
    """Score margin of ``best`` over the best competing corner elsewhere (> 10 mm away).

    A close runner-up counts only if it is a corner too: refined at full resolution, both of
    its edges must be top-face edges and its corner must lie elsewhere. One that fails (a
    groove, a wall bottom, a shadow: the checks that dropped hypotheses before ``best``) or
    that refines onto the same corner (a coarse line a few px off the same edge) is no
    alternative. At most MAX_RIVALS close runners-up are refined (the time budget)."""
    px = view.res
    later = [
        h
        for h in hyps
        if h is not best
        and h.score <= best.score
        and np.linalg.norm(h.vertex - best.vertex) * px > 0.010
    ]
    checked = 0
    for h in later:
        margin = best.score - h.score
        if margin >= RIVAL_MARGIN or checked >= MAX_RIVALS or h.score < 0.8:
            return margin
        checked += 1
        other = _refine_hypothesis(bgr, bgr_f, camera, view, h, plane_z)
        if other is None or not (other.fits[0].matched and other.fits[1].matched):
            continue
        if np.linalg.norm(other.corner_base[:2] - refined.corner_base[:2]) > 0.010:
            return margin
    return best.score - (later[checked].score if len(later) > checked else 0.0)


def locate_corner(
    image_bgr: NDArray[np.uint8], camera: CameraModel, plane_z: float
) -> CornerResult:
    """Find the frame's outer corner (top face, plane z = ``plane_z``) in a fixed-camera image.

    Raises InputError for bad input and NothingFoundError when no corner is found with
    confidence (no corner rather than a wrong one).
    """
    import time

    t_start = time.perf_counter()
    bgr = _bgr_checked(image_bgr, camera)
    if not np.isfinite(plane_z):
        raise InputError(f"--plane-z: expected a finite height in metres, got {plane_z}")
    hyps, view, _ = _coarse(bgr, camera, plane_z)
    t_coarse = time.perf_counter()
    if not hyps or hyps[0].score < 0.8:
        raise NothingFoundError("no window corner found in the image")
    px = view.res
    bgr_f = bgr.astype(np.float32)
    # Refine the best hypotheses in turn: one whose edges do not both show a top-face step
    # at full resolution is dropped (it was a groove, a table line or a shadow).
    # A hypothesis whose refined corner lies far from its coarse vertex (a line on the top
    # face whose full-resolution step search reached the real edge beyond it) found that
    # corner by chance: the next hypotheses are refined too, and one that refines to the
    # same corner from a coarse vertex near it is taken instead (else the first one stands,
    # with its low coarse/fine agreement). Rivals are still counted against the first.
    first: tuple[_Hypothesis, _Refined] | None = None
    found: tuple[_Hypothesis, _Refined] | None = None
    tried: list[_Hypothesis] = []
    for h in hyps:
        if len(tried) >= MAX_REFINE or h.score < 0.8:
            break
        if any(np.linalg.norm(h.vertex - o.vertex) * px < 0.004 for o in tried):
            continue
        tried.append(h)
        r = _refine_hypothesis(bgr, bgr_f, camera, view, h, plane_z)
        if r is None or not (r.fits[0].matched and r.fits[1].matched):
            continue
        if first is None:
            first = found = (h, r)
        elif np.linalg.norm(r.corner_base - first[1].corner_base) > 0.004:
            continue  # another corner: no second view of the first one
        if np.linalg.norm(r.corner_base[:2] - view.view_to_base(h.vertex)) <= COARSE_FINE_M:
            found = (h, r)
            break
    if first is None or found is None:
        raise NothingFoundError("no corner whose two edges are both found at full resolution")
    best, refined = found
    margin = _runner_up_margin(bgr, bgr_f, camera, view, hyps, first[0], first[1], plane_z)
    fits, corner_px, corner_base, dirs = (
        refined.fits,
        refined.corner_px,
        refined.corner_base,
        refined.dirs,
    )
    fa, fb = fits[0].inlier_fraction, fits[1].inlier_fraction
    v_b = view.view_to_base(best.vertex)
    seam = dirs[0] + dirs[1]
    seam /= np.linalg.norm(seam)
    ortho_err = abs(float(np.degrees(np.arccos(np.clip(dirs[0] @ dirs[1], -1, 1)))) - 90.0)
    shift = float(np.linalg.norm(corner_base[:2] - v_b))
    t_end = time.perf_counter()

    # --- confidence ---------------------------------------------------------------------
    factors = {
        "edge support": float(np.clip(best.outer, 0, 1)),
        "inner edges": float(np.clip((best.inner - 0.2) / 0.4, 0, 1)),
        "edge fit": float(np.clip(min(fa, fb) / 0.6, 0, 1)),
        "top-face colour": 1.0 if fits[0].matched and fits[1].matched else 0.6,
        "right angle": float(np.clip(1.0 - (ortho_err - 1.5) / 3.0, 0, 1)),
        "coarse/fine agreement": float(np.clip(1.0 - (shift - COARSE_FINE_M) / 0.01, 0, 1)),
        "runner-up margin": float(np.clip(margin / 0.5, 0, 1) ** 0.5),
    }
    conf = float(np.prod(list(factors.values())))
    if conf < MIN_CONFIDENCE:
        weakest = min(factors, key=lambda name: factors[name])
        raise NothingFoundError(
            f"corner not certain enough (confidence {conf:.2f}; weakest: {weakest} "
            f"{factors[weakest]:.2f})"
        )

    w_m = best.width_px * px
    lines_px = {
        "edge_a": _polyline_px(camera, corner_base[:2], dirs[0], best.len1 * px, plane_z),
        "edge_b": _polyline_px(camera, corner_base[:2], dirs[1], best.len2 * px, plane_z),
        "inner_a": _polyline_px(
            camera,
            corner_base[:2] + w_m * dirs[1] + w_m * dirs[0],
            dirs[0],
            max(best.len1 * px - w_m, 0.01),
            plane_z,
        ),
        "inner_b": _polyline_px(
            camera,
            corner_base[:2] + w_m * dirs[0] + w_m * dirs[1],
            dirs[1],
            max(best.len2 * px - w_m, 0.01),
            plane_z,
        ),
        "seam": _polyline_px(camera, corner_base[:2], seam, w_m * np.sqrt(2), plane_z),
    }
    return CornerResult(
        corner_px=corner_px,
        corner_base_m=corner_base,
        seam_direction_base=seam,
        confidence=conf,
        profile_width_m=w_m,
        lines_px=lines_px,
        timings_ms={
            "coarse": 1e3 * (t_coarse - t_start),
            "refine": 1e3 * (t_end - t_coarse),
            "total": 1e3 * (t_end - t_start),
        },
    )


def _dir_to_base(view: TopView, d_view: Array) -> Array:
    """A top-view direction as a unit base-frame xy direction (the view flips y)."""
    d = np.array([d_view[0], -d_view[1]])
    out: Array = d / np.linalg.norm(d)
    return out


def _polyline_px(
    camera: CameraModel, start: Array, d: Array, length: float, plane_z: float, n: int = 24
) -> Array:
    t = np.linspace(0.0, length, n)
    pts = np.column_stack([start + t[:, None] * d, np.full(n, plane_z)])
    out: Array = camera.project_base(pts)
    return out


def draw_corner(image: NDArray[np.uint8], result: CornerResult) -> NDArray[np.uint8]:
    """A copy of ``image`` (BGR) with the found edges, seam and corner drawn, for reports."""
    out = image.copy() if image.ndim == 3 else cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
    colours = {
        "edge_a": (0, 200, 255),
        "edge_b": (0, 200, 255),
        "inner_a": (255, 160, 0),
        "inner_b": (255, 160, 0),
        "seam": (0, 0, 255),
    }
    for name, poly in result.lines_px.items():
        ok = np.all(np.isfinite(poly), axis=1)
        if ok.sum() < 2:
            continue
        pts = np.round(poly[ok] * 16).astype(np.int32)
        cv2.polylines(out, [pts], False, colours.get(name, (0, 255, 0)), 2, cv2.LINE_AA, shift=4)
    c = np.round(result.corner_px * 16).astype(np.int32)
    cv2.circle(out, (int(c[0]), int(c[1])), 8 * 16, (0, 0, 255), 2, cv2.LINE_AA, shift=4)
    label = f"conf {result.confidence:.2f}"
    cv2.putText(
        out,
        label,
        (int(result.corner_px[0]) + 12, int(result.corner_px[1]) - 12),
        cv2.FONT_HERSHEY_SIMPLEX,
        0.7,
        (0, 0, 255),
        2,
        cv2.LINE_AA,
    )
    return out
