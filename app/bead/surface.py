"""The base part's surface without the bead: a robust bivariate-spline fit over a local chart.

The part is seen by one depth camera, so it is a height field over its principal plane: PCA of
the cloud gives a frame (u, v, w) with w along the smallest spread. The surface is
w = f(u, v), a tensor-product cubic B-spline fitted by penalised least squares (P-spline: the
third differences of the coefficients are penalised, so quadratic shapes — planes, cylinders,
saddles — cost nothing and gaps such as the strip under the bead are bridged by the smoothest
continuation of the part around them, not by a flat chord).

The bead is what the part is not: points far above the fit are excluded, the exclusion is
dilated in the (u, v) image so that the bead's low edges go with its crest, and the fit is
repeated — coarse knots first (they cannot follow a 5-14 mm bead), then finer ones. Which side
of the part the bead lies on is read from the residuals' tails: a bead is a one-sided tail.

Why our own P-spline rather than scipy's SmoothBivariateSpline: that one picks knots to meet a
smoothing target, is slow for 10^4 points, and leaves the strip under the bead unconstrained;
scipy's ``BSpline.design_matrix`` gives the sparse basis, and a sparse solve does the rest.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray
from scipy.interpolate import BSpline
from scipy.ndimage import binary_dilation
from scipy.sparse.linalg import spsolve

Array = NDArray[np.float64]
Mask = NDArray[np.bool_]


@dataclass(frozen=True)
class Frame:
    """Orthonormal frame: rows of ``axes`` are e_u, e_v, e_w (e_w: from the part to the bead)."""

    origin: Array
    axes: Array

    def local(self, points: Array) -> Array:
        return (np.asarray(points) - self.origin) @ self.axes.T

    def world(self, local: Array) -> Array:
        return np.asarray(local) @ self.axes + self.origin

    def world_vectors(self, local: Array) -> Array:
        return np.asarray(local) @ self.axes

    def flipped(self) -> Frame:
        """The same plane seen from the other side (w and v negated: still right-handed)."""
        return Frame(self.origin, self.axes * np.array([[1.0], [-1.0], [-1.0]]))


def principal_frame(points: Array, max_points: int = 20000, seed: int = 0) -> Frame:
    """PCA frame of the cloud: origin at the centroid, e_w along the least spread."""
    pts = np.asarray(points, dtype=np.float64)
    if len(pts) > max_points:
        pts = pts[np.random.default_rng(seed).choice(len(pts), max_points, replace=False)]
    origin = np.median(pts, axis=0)
    _, _, vt = np.linalg.svd(pts - origin, full_matrices=False)
    axes = vt.copy()
    if np.linalg.det(axes) < 0:
        axes[2] *= -1
    return Frame(origin=origin, axes=axes)


@dataclass(frozen=True)
class Raster:
    """A pixel grid over the (u, v) chart: pixel (i, j) covers u in lo_u + i*px, v likewise."""

    lo: Array
    px: float
    shape: tuple[int, int]

    @staticmethod
    def around(uv: Array, px: float, pad: int = 2) -> Raster:
        lo = uv.min(0) - pad * px
        hi = uv.max(0) + pad * px
        shape = tuple(int(x) for x in np.ceil((hi - lo) / px).astype(int) + 1)
        return Raster(lo=lo, px=px, shape=(shape[0], shape[1]))

    def index(self, uv: Array) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        ij = np.floor((np.asarray(uv) - self.lo) / self.px).astype(np.int64)
        return (
            np.clip(ij[:, 0], 0, self.shape[0] - 1),
            np.clip(ij[:, 1], 0, self.shape[1] - 1),
        )

    def centres(self, i: Array, j: Array) -> Array:
        return np.stack([self.lo[0] + (i + 0.5) * self.px, self.lo[1] + (j + 0.5) * self.px], -1)

    def paint(self, uv: Array, values: Array | None = None) -> tuple[Array, Array]:
        """Per-pixel sum of ``values`` (or counts) and counts."""
        i, j = self.index(uv)
        flat = i * self.shape[1] + j
        size = self.shape[0] * self.shape[1]
        counts = np.bincount(flat, minlength=size).astype(np.float64)
        sums = counts if values is None else np.bincount(flat, weights=values, minlength=size)
        return sums.reshape(self.shape), counts.reshape(self.shape)

    def lookup(self, image: Array, uv: Array) -> Array:
        i, j = self.index(uv)
        return image[i, j]


def _basis(x: Array, lo: float, hi: float, spacing: float) -> tuple[sp.csr_matrix, int]:
    n_int = max(1, int(np.ceil((hi - lo) / spacing)))
    inner = np.linspace(lo, hi, n_int + 1)
    t = np.concatenate([[lo] * 3, inner, [hi] * 3])
    xc = np.clip(x, lo, hi - 1e-12 * max(1.0, abs(hi)))
    return BSpline.design_matrix(xc, t, 3).tocsr(), n_int + 3


def _diff_penalty(k: int, order: int = 3) -> sp.csr_matrix:
    d = sp.eye(k, format="csr")
    for _ in range(order):
        d = d[1:] - d[:-1]
    return (d.T @ d).tocsr()


@dataclass(frozen=True)
class Spline2D:
    """w = f(u, v): clamped cubic tensor B-spline on [lo, hi] with uniform knot ``spacing``."""

    lo: Array
    hi: Array
    spacing: float
    coef: Array  # (Ku * Kv,)
    shape: tuple[int, int]

    def design(self, uv: Array) -> sp.csr_matrix:
        return _tensor_design(uv, self.lo, self.hi, self.spacing)[0]

    def __call__(self, uv: Array) -> Array:
        return np.asarray(self.design(uv) @ self.coef)

    def on_grid(self, gu: Array, gv: Array) -> Array:
        """Values on the grid ``gu × gv`` by separable evaluation (fast for many points)."""
        bu, ku = _basis(gu, self.lo[0], self.hi[0], self.spacing)
        bv, kv = _basis(gv, self.lo[1], self.hi[1], self.spacing)
        coef = self.coef.reshape(ku, kv)
        return np.asarray(bu @ (bv @ coef.T).T)

    def gradient(self, uv: Array) -> Array:
        """(N, 2) partial derivatives by central differences (step 1e-4 of the knot spacing)."""
        h = self.spacing * 1e-2
        out = np.empty((len(uv), 2))
        for k in range(2):
            step = np.zeros(2)
            step[k] = h
            out[:, k] = (self(uv + step) - self(uv - step)) / (2 * h)
        return out


def _tensor_design(
    uv: Array, lo: Array, hi: Array, spacing: float
) -> tuple[sp.csr_matrix, tuple[int, int]]:
    bu, ku = _basis(uv[:, 0], lo[0], hi[0], spacing)
    bv, kv = _basis(uv[:, 1], lo[1], hi[1], spacing)
    n = len(uv)
    # Every row of a cubic basis has exactly 4 non-zeros (clamped knots, x inside [lo, hi]).
    du = bu.data.reshape(n, 4)
    dv = bv.data.reshape(n, 4)
    iu = bu.indices.reshape(n, 4)
    iv = bv.indices.reshape(n, 4)
    data = (du[:, :, None] * dv[:, None, :]).reshape(n, 16)
    cols = (iu[:, :, None] * kv + iv[:, None, :]).reshape(n, 16)
    rows = np.repeat(np.arange(n), 16)
    mat = sp.csr_matrix((data.ravel(), (rows, cols.ravel())), shape=(n, ku * kv))
    return mat, (ku, kv)


def fit_spline(
    uv: Array,
    w: Array,
    weights: Array,
    lo: Array,
    hi: Array,
    spacing: float,
    smooth: float = 1e-3,
    design: tuple[sp.csr_matrix, tuple[int, int]] | None = None,
) -> Spline2D:
    """Weighted penalised least squares; ``smooth`` scales the third-difference penalty.

    ``design``: the basis at ``uv`` from ``_tensor_design``, when the caller refits often.
    """
    B, (ku, kv) = design or _tensor_design(uv, lo, hi, spacing)
    W = sp.diags(weights)
    BtW = B.T @ W
    A = BtW @ B
    P = sp.kron(_diff_penalty(ku), sp.eye(kv)) + sp.kron(sp.eye(ku), _diff_penalty(kv))
    # Scale the penalty to the data term, and a tiny ridge keeps empty cells determined.
    scale = float(A.diagonal().mean()) or 1.0
    A = A + smooth * scale * P + 1e-8 * scale * sp.eye(ku * kv)
    coef = np.asarray(spsolve(A.tocsc(), BtW @ w))
    return Spline2D(lo=lo, hi=hi, spacing=spacing, coef=coef, shape=(ku, kv))


class _Fitter:
    """Refits on one point set with cached bases: returns the spline and its residuals."""

    def __init__(self, uv: Array, w: Array) -> None:
        self.uv, self.w = uv, w
        self.lo, self.hi = uv.min(0), uv.max(0)
        self._cache: dict[float, tuple[sp.csr_matrix, tuple[int, int]]] = {}

    def __call__(self, weights: Array, spacing: float) -> tuple[Spline2D, Array]:
        if spacing not in self._cache:
            self._cache[spacing] = _tensor_design(self.uv, self.lo, self.hi, spacing)
        design = self._cache[spacing]
        s = fit_spline(self.uv, self.w, weights, self.lo, self.hi, spacing, design=design)
        return s, self.w - np.asarray(design[0] @ s.coef)


def robust_sigma(r: Array) -> float:
    """1.4826 × median absolute deviation: the noise σ unaffected by bead and outliers."""
    if r.size == 0:
        return 0.0
    return float(1.4826 * np.median(np.abs(r - np.median(r))))


@dataclass(frozen=True)
class GridSurface:
    """The spline sampled every ``px`` with its slope, for bilinear lookups of 10^5 points.

    Bilinear error at 0.25 mm pixels on a 50 mm radius is h²κ/8 ≈ 0.2 µm: negligible.
    """

    lo: Array
    px: float
    w: Array
    inv_norm: Array  # 1 / sqrt(1 + |grad w|^2): converts a w offset to a normal distance

    @staticmethod
    def from_spline(spline: Spline2D, px: float = 0.25e-3) -> GridSurface:
        n = np.ceil((spline.hi - spline.lo) / px).astype(int) + 1
        gu = spline.lo[0] + px * np.arange(n[0])
        gv = spline.lo[1] + px * np.arange(n[1])
        w = spline.on_grid(
            np.clip(gu, spline.lo[0], spline.hi[0]), np.clip(gv, spline.lo[1], spline.hi[1])
        )
        du, dv = np.gradient(w, px)
        return GridSurface(
            lo=spline.lo.copy(), px=px, w=w, inv_norm=1.0 / np.sqrt(1 + du**2 + dv**2)
        )

    def sample(self, image: Array, uv: Array) -> Array:
        from scipy.ndimage import map_coordinates

        coords = ((np.asarray(uv) - self.lo) / self.px).T
        return np.asarray(map_coordinates(image, coords, order=1, mode="nearest"))


@dataclass(frozen=True)
class SurfaceModel:
    """The fitted base surface in a frame whose +w points from the part to the bead."""

    frame: Frame
    spline: Spline2D
    sigma: float  # noise σ of the fit points about the surface (m)
    grid: GridSurface

    def uvw(self, points: Array) -> Array:
        return self.frame.local(points)

    def residual(self, points: Array, uvw: Array | None = None) -> Array:
        """Signed distance along the surface normal (+: bead side), first order in the slope."""
        q = self.uvw(points) if uvw is None else uvw
        uv = q[:, :2]
        return (q[:, 2] - self.grid.sample(self.grid.w, uv)) * self.grid.sample(
            self.grid.inv_norm, uv
        )

    def residual_exact(self, uvw: Array) -> Array:
        """As ``residual`` but from the spline itself (for a few points)."""
        g = self.spline.gradient(uvw[:, :2])
        return (uvw[:, 2] - self.spline(uvw[:, :2])) / np.sqrt(1.0 + (g**2).sum(1))

    def surface_points(self, uv: Array) -> Array:
        """World points on the fitted surface at chart positions ``uv``."""
        w = self.spline(uv)
        return self.frame.world(np.column_stack([uv, w]))

    def normals(self, uv: Array) -> Array:
        """World unit normals (towards the bead side) at chart positions ``uv``."""
        g = self.spline.gradient(uv)
        n = np.column_stack([-g[:, 0], -g[:, 1], np.ones(len(uv))])
        n /= np.linalg.norm(n, axis=1, keepdims=True)
        return self.frame.world_vectors(n)


@dataclass(frozen=True)
class SurfaceFit:
    model: SurfaceModel
    uvw: Array  # fit points in the model frame
    excluded: Mask  # fit points left out as bead or outlier


def _knot_spacing(uv: Array, target: float, max_knots: int = 40) -> float:
    extent = float(np.ptp(uv, axis=0).max())
    return max(target, extent / max_knots)


def _symmetric_fit_residual(fit: _Fitter, spacing: float) -> Array:
    weights = np.ones(len(fit.w))
    for _ in range(4):
        _, r = fit(weights, spacing)
        sig = max(robust_sigma(r[weights > 0]), 1e-6)
        weights = (np.abs(r) < 2.5 * sig).astype(np.float64)
    return r


def _exclusion(r: Array, uv: Array, raster: Raster, disk: Mask) -> Mask:
    """Points to leave out of the next fit: a one-sided bead patch (dilated) and gross outliers.

    A bead is a patch of high points, found on the 3×3-pixel mean residual (noise ÷ ~3, so a
    0.5 mm bead in 0.15 mm noise stands out), dilated so the bead's low edges go with its
    crest. Patches that lie mostly along the cloud's outer border are where the fit bends
    too little at a steep edge, not beads: they stay in the fit.
    """
    sig = max(robust_sigma(r), 1e-6)
    med = float(np.median(r))
    gross = np.abs(r - med) > 6 * sig
    box, counts = _box_image(raster, uv, r - med, ~gross)
    valid = counts > 0
    sig_box = max(robust_sigma(box[valid]), 1e-7)
    high = valid & (box > 2.5 * sig_box)
    # The border is that of all the data: a bead's crest (gross, left out of the box means)
    # must not look like a gap in the part whose edge the bead's flanks would then run along.
    _, any_points = raster.paint(uv)
    high = drop_border_patches(high, any_points > 0)
    bead_px = binary_dilation(high, structure=disk)
    return np.asarray(raster.lookup(bead_px, uv) | gross)


def _side_score(r: Array, uv: Array, raster: Raster) -> float:
    """Volume standing out above the fit minus volume sunk below it (3×3-pixel means).

    Pixel means cut the noise about threefold, so a 0.5 mm bead counts in full; seen from the
    wrong side the bead is a trench, and its sunk volume outweighs whatever its flanks or
    the part's own shape push up.
    """
    med = float(np.median(r))
    box, counts = _box_image(raster, uv, r - med, np.ones(len(r), dtype=bool))
    valid = counts > 0
    b = box[valid]
    sb = max(robust_sigma(b), 1e-7)
    return float(np.clip(b - 3 * sb, 0, None).sum() - np.clip(-b - 3 * sb, 0, None).sum())


def _box_image(
    raster: Raster, uv: Array, values: Array, keep: Mask, size: int = 3
) -> tuple[Array, Array]:
    from scipy.ndimage import uniform_filter

    s, c = raster.paint(uv[keep], values[keep])
    s = uniform_filter(s, size=size, mode="constant")
    c = uniform_filter(c, size=size, mode="constant")
    mean = np.divide(s, c, out=np.zeros_like(s), where=c > 0)
    _, own = raster.paint(uv[keep])
    return mean, own


def drop_border_patches(mask: Mask, valid: Mask, border_px: int = 3, max_frac: float = 0.4) -> Mask:
    """Remove connected patches of ``mask`` whose outline runs mostly along the data's border.

    ``valid``: pixels holding data. The border is the outer band of the data's footprint
    (holes and dropouts inside it filled, so a bead around a hole keeps its outline inside).
    """
    from scipy import ndimage

    footprint = ndimage.binary_fill_holes(ndimage.binary_closing(valid, iterations=3))
    band = footprint & ~ndimage.binary_erosion(footprint, iterations=border_px)
    lab, n = ndimage.label(mask)
    if n == 0:
        return mask
    outline = mask & ~ndimage.binary_erosion(mask)
    per = ndimage.sum_labels(outline, lab, index=np.arange(1, n + 1))
    on_band = ndimage.sum_labels(outline & band, lab, index=np.arange(1, n + 1))
    frac = on_band / np.maximum(per, 1)
    keep = np.flatnonzero(frac <= max_frac) + 1
    return np.asarray(np.isin(lab, keep))


def fit_surface(
    points: Array,
    coarse_mm: float = 25.0,
    mid_mm: float = 14.0,
    dilate_mm: float = 1.5,
    frame: Frame | None = None,
) -> SurfaceFit:
    """Fit the part surface under and around the bead (points in metres, downsampled).

    Returns the model and which of ``points`` were excluded (bead candidates, outliers).
    """
    frame = frame or principal_frame(points)
    q = frame.local(points)
    uv, w = q[:, :2], q[:, 2]
    coarse = _knot_spacing(uv, coarse_mm * 1e-3, 8)
    mid = _knot_spacing(uv, mid_mm * 1e-3, 20)
    raster = Raster.around(uv, px=0.5e-3)
    dil = max(1, int(round(dilate_mm * 1e-3 / raster.px)))
    disk = _disk(dil)

    # 1. A symmetric robust coarse fit: its knots are too far apart to follow even a 14 mm
    # bead, so its residuals show the bead (on one side or the other) for the first exclusion.
    base_fitter = _Fitter(uv, w)
    r_coarse = _symmetric_fit_residual(base_fitter, coarse)

    # 2. For each side the bead may be on: exclude what stands out on that side (dilated in
    # the chart so the bead's low edges go too) and refit with mid knots. Each refit never
    # sees the bead, so it cannot rise into it, while a region the coarse fit merely missed
    # (a tight corner) is readmitted. The right side is the one where what stands out is a
    # large volume on the bead side and little on the other; seen from the wrong side the
    # bead is a trench and the volume lies below.
    found: list[tuple[float, float, Frame, _Fitter, Array, Mask, Raster]] = []
    for sign, seed_r in ((1.0, r_coarse), (-1.0, r_coarse)):
        fr = frame if sign > 0 else frame.flipped()
        wi = w if sign > 0 else -w
        uvi = uv if sign > 0 else uv * np.array([1.0, -1.0])
        rast = Raster.around(uvi, px=0.5e-3)
        fitter = base_fitter if sign > 0 else _Fitter(uvi, wi)
        r = sign * seed_r
        excluded = np.zeros(len(wi), dtype=bool)
        for _ in range(3):
            # Grow only: a wide bead half-followed by a fit must not win its points back.
            excluded |= _exclusion(r, uvi, rast, disk)
            s, r = fitter((~excluded).astype(np.float64), mid)
        score = _side_score(r, uvi, rast)
        found.append((score, float(excluded.mean()), fr, fitter, r, excluded, rast))
    # The side whose trimmed volume is largest is the bead's. (Known weak case: a tight
    # fillet seen from behind is a ridge that trims like a bead; see the bench notes.)
    _, _, frame, fitter, r, excluded, raster = max(found, key=lambda f: f[0])
    uv, w = fitter.uv, fitter.w

    # 3. One more pass at the same knots. Finer knots were tried and dropped: across the
    # 14-17 mm gap a wide bead leaves, a 7 mm spline extrapolates noisy curvature from the
    # gap's edges and rose up to 0.8 mm into the bead (measured on convex cylinders).
    excluded |= _exclusion(r, uv, raster, disk)
    s, r = fitter((~excluded).astype(np.float64), mid)
    sigma = robust_sigma(r[~excluded])
    model = SurfaceModel(frame=frame, spline=s, sigma=sigma, grid=GridSurface.from_spline(s))
    return SurfaceFit(model=model, uvw=np.column_stack([uv, w]), excluded=excluded)


def _disk(radius: int) -> Mask:
    y, x = np.mgrid[-radius : radius + 1, -radius : radius + 1]
    return (x * x + y * y) <= radius * radius
