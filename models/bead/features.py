"""Per-point input features of the bead PointNet, normalised per cloud.

Raw xyz says little about a bead 0.5 mm high on a part 80 mm across; what separates bead from
part is local geometry. Every feature is measured against the robust fit of the part's surface
(app.bead.geometry) and scaled by the cloud's own noise σ or crest height, so the network sees
the same numbers whatever the part's pose, curvature, noise level or bead size:

 0  residual / σ                  the point's own height above the part, in noise units
 1  smoothed residual / σ_s       ~1.5 mm mean (3×3 pixels): noise averaged down
 2  pixel residual / σ            the point's 0.5 mm pixel: sharper at steep bead flanks
 3  5×5 smoothed residual / H     wider context, in units of the crest height H
 4  residual / H
 5  smoothed residual / H
 6  signed distance to the classical mask's outline / 5 mm (+ inside)
 7  classical label (0/1)
 8  outlier flag (0/1)
 9  u / 40 mm, 10  v / 40 mm      position in the part's chart (centred)
11  log10 σ_s / H                 how hard this cloud is (low beads in high noise)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from app.bead.geometry import CloudGeometry, _box_mean, analyse
from app.bead.segment import bead_pixels

Array = NDArray[np.float64]

N_FEATURES = 12


@dataclass(frozen=True)
class PointFeatures:
    features: NDArray[np.float32]  # (N, N_FEATURES)
    geometry: CloudGeometry
    classical: NDArray[np.uint8]  # (N,) the classical segmenter's labels
    crest_m: float  # H: the cloud's bead crest height scale


def compute_features(points: Array, geom: CloudGeometry | None = None) -> PointFeatures:
    """Features for every point of ``points`` (metres, input order)."""
    g = geom or analyse(points)
    uv = g.uvw[:, :2]
    keep = ~g.outlier
    mask = bead_pixels(g)
    classical = (g.raster.lookup(mask, uv) & keep & np.isfinite(g.smooth)).astype(np.uint8)
    smooth = np.nan_to_num(g.smooth, nan=0.0)
    px1, _ = _box_mean(g.raster, uv, g.residual, keep, 1)
    px5, _ = _box_mean(g.raster, uv, g.residual, keep, 5)
    r1 = np.nan_to_num(g.raster.lookup(px1, uv), nan=0.0)
    r5 = np.nan_to_num(g.raster.lookup(px5, uv), nan=0.0)
    if classical.any():
        crest = float(np.quantile(smooth[classical == 1], 0.9))
    else:
        crest = float(np.quantile(smooth[keep], 0.999)) if keep.any() else g.sigma
    crest = max(crest, 3 * g.sigma_smooth, 1e-5)
    inside = ndimage.distance_transform_edt(mask) if mask.any() else np.zeros(mask.shape)
    outside = ndimage.distance_transform_edt(~mask) if mask.any() else np.full(mask.shape, 1e3)
    sdist = (inside - outside) * g.raster.px
    d = g.raster.lookup(sdist, uv)
    centre = np.nanmedian(uv, axis=0)
    f = np.empty((len(uv), N_FEATURES), dtype=np.float32)
    f[:, 0] = np.clip(g.residual / g.sigma, -20, 60) / 10
    f[:, 1] = np.clip(smooth / g.sigma_smooth, -20, 200) / 20
    f[:, 2] = np.clip(r1 / g.sigma, -20, 60) / 10
    f[:, 3] = np.clip(r5 / crest, -2, 3)
    f[:, 4] = np.clip(g.residual / crest, -2, 3)
    f[:, 5] = np.clip(smooth / crest, -2, 3)
    f[:, 6] = np.clip(d / 5e-3, -2, 2)
    f[:, 7] = classical
    f[:, 8] = g.outlier
    f[:, 9:11] = np.clip((uv - centre) / 40e-3, -3, 3)
    f[:, 11] = np.log10(g.sigma_smooth / crest)
    return PointFeatures(features=f, geometry=g, classical=classical, crest_m=crest)
