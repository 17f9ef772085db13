"""Classical bead segmentation: residual height above the fitted part, hysteresis, components.

A point is bead when the part's surface, fitted without the bead (app.bead.surface), lies
clearly below it. The smoothed residual is thresholded with hysteresis in the chart image —
seeds at a height no noise reaches, grown through pixels that are merely above the noise —
so the bead's low edges join its crest while isolated noise never starts a region. Small
components are specks; the bead is the large ones.

This is both the fallback segmenter and the baseline the PointNet is measured against.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage
from skimage.filters import apply_hysteresis_threshold

from app.bead.geometry import CloudGeometry
from app.bead.surface import drop_border_patches

Mask = NDArray[np.bool_]

HIGH_K = 5.0  # seeds: smoothed residual above HIGH_K σ_smooth (and above MIN_SEED_M)
LOW_K = 2.0  # growth: above LOW_K σ_smooth
MIN_SEED_M = 0.15e-3  # a bead is at least 0.5 mm high: its crest is far above this
MIN_AREA_M2 = 12e-6  # components smaller than 12 mm^2 are specks, not a bead


def residual_image(geom: CloudGeometry) -> NDArray[np.float64]:
    """Raster image of the smoothed residual (NaN where no point falls)."""
    r = geom.raster
    uv = geom.uvw[:, :2]
    keep = ~geom.outlier & np.isfinite(geom.smooth)
    s, c = r.paint(uv[keep], geom.smooth[keep])
    return np.divide(s, c, out=np.full_like(s, np.nan), where=c > 0)


def bead_pixels(geom: CloudGeometry, high_k: float = HIGH_K, low_k: float = LOW_K) -> Mask:
    """Bead mask in the chart raster."""
    img = residual_image(geom)
    filled = np.nan_to_num(img, nan=0.0)
    high = max(high_k * geom.sigma_smooth, MIN_SEED_M)
    low = low_k * geom.sigma_smooth
    mask = apply_hysteresis_threshold(filled, low, high)
    mask = drop_border_patches(mask, np.isfinite(img))
    # Pixels with no points (dropout, holes) inside the bead belong to it for the picture and
    # the skeleton; close them without growing the outline.
    empty = ~np.isfinite(img)
    closed = ndimage.binary_closing(mask, structure=np.ones((3, 3)), iterations=2)
    mask = mask | (closed & empty)
    mask = ndimage.binary_fill_holes(mask) & (mask | empty)
    lab, n = ndimage.label(mask)
    if n == 0:
        return mask
    areas = ndimage.sum_labels(np.ones_like(filled), lab, index=np.arange(1, n + 1))
    areas *= geom.raster.px**2
    big = areas >= max(MIN_AREA_M2, 0.1 * areas.max())
    return np.isin(lab, np.flatnonzero(big) + 1)


def classical_labels(geom: CloudGeometry) -> NDArray[np.uint8]:
    """One label per input point (1 = bead).

    Its pixel is bead, it is not an outlier, and its own residual is above 1 σ: the smoothed
    image spreads a steep flank about one pixel outwards, and the point's unsmoothed height
    undoes that (measured: 98.8 % -> 99.4 % mean accuracy on 20 synthetic clouds).
    """
    mask = bead_pixels(geom)
    on = geom.raster.lookup(mask, geom.uvw[:, :2])
    own = geom.residual > geom.sigma
    return (on & own & ~geom.outlier & np.isfinite(geom.smooth)).astype(np.uint8)
