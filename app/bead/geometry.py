"""Per-point geometry of a bead cloud: base surface fit, height above it, outlier flags.

This is the classical segmenter's core and the PointNet's input features: both see the same
residual height above a robust fit of the part (app.bead.surface), smoothed over a small patch
of the chart so that sensor noise (σ up to 0.15 mm) averages down before it is compared with a
bead edge only a few tenths of a millimetre high.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.ndimage import uniform_filter

from app.bead.preprocess import largest_cluster, voxel_grid_filter
from app.bead.surface import Frame, Raster, SurfaceModel, fit_surface, principal_frame, robust_sigma
from app.errors import NothingFoundError

Array = NDArray[np.float64]
Mask = NDArray[np.bool_]

FIT_VOXEL = 0.6e-3  # m: the voxel filter before the surface fit (averages noise, bounds cost)
RASTER_PX = 0.5e-3  # m: chart pixel for smoothing, morphology and the skeleton


@dataclass(frozen=True)
class CloudGeometry:
    """Everything per point the segmenters need, for the cloud in input order."""

    model: SurfaceModel
    raster: Raster
    uvw: Array  # (N, 3) chart coordinates and height along the frame's w
    residual: Array  # (N,) m above the fitted surface, along its normal
    smooth: Array  # (N,) m, residual averaged over ~1.5 mm around the point (NaN: no support)
    outlier: Mask  # (N,) isolated or off-surface points
    sigma: float  # noise σ of single points about the surface (m)
    sigma_smooth: float  # σ of ``smooth`` on the bare part (m)
    counts: Array  # raster: points per pixel


def _box_mean(
    raster: Raster, uv: Array, values: Array, keep: Mask, size: int
) -> tuple[Array, Array]:
    s, c = raster.paint(uv[keep], values[keep])
    s = uniform_filter(s, size=size, mode="constant")
    c = uniform_filter(c, size=size, mode="constant")
    mean = np.divide(s, c, out=np.full_like(s, np.nan), where=c > 0.5 / size**2)
    return mean, c * size**2


def isolated_points(points: Array, spacing: float, k: int = 3, factor: float = 3.0) -> Mask:
    """Points whose k-th nearest neighbour is farther than ``factor`` × ``spacing``.

    Run on the voxel means (one per 0.6 mm voxel), so cost does not grow with the sensor's
    density. Flying pixels and stray returns stand alone in 3D; the steep flank of a bead does
    not, so this flags outliers without mistaking a bead edge for one (a residual test would).
    """
    from scipy.spatial import cKDTree

    dist, _ = cKDTree(points).query(points, k=k + 1)
    return dist[:, k] > factor * spacing


TALL_M = 8e-3  # beyond this off the dominant plane a point is other geometry, not bead


def ransac_plane(
    points: Array, threshold: float, iterations: int, seed: int = 0
) -> tuple[float, float, float, float]:
    """Plane (a, b, c, d), |(a, b, c)| = 1, with most points within ``threshold``: RANSAC.

    Seeded, so one cloud gives one answer. Numpy rather than Open3D's ``segment_plane``:
    Open3D's import alone costs 0.6-1.1 s of a cold command (measured), and 150 three-point
    samples scored against a few thousand points is one matrix product.
    """
    rng = np.random.default_rng(seed)
    n = len(points)
    if n < 3:
        raise NothingFoundError(f"only {n} points: too few to find a plane")
    idx = np.array([rng.choice(n, 3, replace=False) for _ in range(iterations)])
    p0, p1, p2 = points[idx[:, 0]], points[idx[:, 1]], points[idx[:, 2]]
    normal = np.cross(p1 - p0, p2 - p0)
    norm = np.linalg.norm(normal, axis=1)
    ok = norm > 1e-12
    normal, p0 = normal[ok] / norm[ok, None], p0[ok]
    if len(normal) == 0:
        raise NothingFoundError("no plane found: the points are collinear")
    offset = -(normal * p0).sum(1)
    inliers = (np.abs(points @ normal.T + offset) < threshold).sum(0)
    best = int(np.argmax(inliers))
    # Refine on the best sample's inliers (least squares), as segment_plane does.
    near = np.abs(points @ normal[best] + offset[best]) < threshold
    q = points[near]
    centre = q.mean(0)
    nrm = np.linalg.svd(q - centre, full_matrices=False)[2][2]
    return float(nrm[0]), float(nrm[1]), float(nrm[2]), float(-nrm @ centre)


def _frame_for(points: Array) -> tuple[Frame, Mask]:
    """The chart's frame, and which points are other geometry standing far off the part.

    Normally the principal plane (PCA). When that plane stands more than 60° off the cloud's
    dominant plane (RANSAC) holding at least 30 % of the points, the cloud is no
    height field over its principal plane — a tube standing on a plate, welded round its
    foot — so the chart is the dominant plane and what stands over TALL_M off it is left out.
    """
    frame = principal_frame(points)
    none = np.zeros(len(points), dtype=bool)
    sub = points[:: max(1, len(points) // 5000)]  # RANSAC needs no more than a few thousand
    a, b, c, d = ransac_plane(sub, 0.5e-3, 150)
    inliers = np.flatnonzero(
        np.abs(points @ np.array([a, b, c]) + d) < 0.5e-3 * np.linalg.norm([a, b, c])
    )
    n = np.array([a, b, c]) / np.linalg.norm([a, b, c])
    if len(inliers) < 0.3 * len(points) or abs(float(n @ frame.axes[2])) > np.cos(np.deg2rad(60)):
        return frame, none
    dist = points @ n + d / np.linalg.norm([a, b, c])
    other = np.abs(dist) > TALL_M
    base = principal_frame(points[inliers])
    axes = base.axes.copy()
    if axes[2] @ n < 0:
        axes[1:] *= -1
    return Frame(origin=base.origin, axes=axes), other


def analyse(points: Array, smooth_px: int = 3) -> CloudGeometry:
    """Fit the part and measure every point against it (points in metres, input order)."""
    if len(points) < 50:
        raise NothingFoundError(f"only {len(points)} points: too few to fit a part surface")
    vox, inverse = voxel_grid_filter(points, FIT_VOXEL)
    # DBSCAN on the voxel means keeps the part and drops stray points and specks.
    # DBSCAN on coarser voxels (cost grows with point count; the part is one blob at 1.5 mm).
    coarse, to_coarse = voxel_grid_filter(vox, 2.5 * FIT_VOXEL)
    big = largest_cluster(coarse, eps=4 * 2.5 * FIT_VOXEL, min_points=3)
    in_big = np.zeros(len(coarse), dtype=bool)
    in_big[big] = True
    part = np.flatnonzero(in_big[to_coarse])
    if len(part) < 50:
        raise NothingFoundError("no connected part surface in the cloud")
    frame, other = _frame_for(vox[part])
    if other.any():  # geometry standing far off the base part (a tube on a plate) is not bead
        part = part[~other]
    fit = fit_surface(vox[part], frame=frame)
    model = fit.model
    uvw = model.uvw(points)
    uv = uvw[:, :2]
    residual = model.residual(points, uvw)
    raster = Raster.around(fit.uvw[:, :2], px=RASTER_PX)
    in_part = np.zeros(len(vox), dtype=bool)
    in_part[part] = True
    on_part = in_part[inverse]
    inside = (
        (uv[:, 0] >= raster.lo[0])
        & (uv[:, 1] >= raster.lo[1])
        & (uv[:, 0] < raster.lo[0] + raster.px * raster.shape[0])
        & (uv[:, 1] < raster.lo[1] + raster.px * raster.shape[1])
    )
    # Single-point noise σ: raw points of voxels the fit kept (the fit's own σ is of means).
    fit_kept = np.zeros(len(vox), dtype=bool)
    fit_kept[part[~fit.excluded]] = True
    base_pts = fit_kept[inverse] & inside
    sigma = max(robust_sigma(residual[base_pts]) if base_pts.any() else model.sigma, 1e-6)

    keep = on_part & inside
    lonely = isolated_points(vox, spacing=FIT_VOXEL)
    outlier = ~keep | lonely[inverse]
    mean2, _ = _box_mean(raster, uv, residual, ~outlier, smooth_px)
    smooth = raster.lookup(mean2, uv)
    smooth[~inside] = np.nan
    base = (~outlier) & np.isfinite(smooth) & (smooth < 2 * sigma)
    sigma_smooth = robust_sigma(smooth[base]) if base.any() else sigma / smooth_px
    pix_counts, _ = raster.paint(uv[~outlier])
    return CloudGeometry(
        model=model,
        raster=raster,
        uvw=uvw,
        residual=residual,
        smooth=smooth,
        outlier=outlier,
        sigma=float(sigma),
        sigma_smooth=float(max(sigma_smooth, 1e-7)),
        counts=pix_counts,
    )
