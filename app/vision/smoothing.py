"""A normalised 1-D Gaussian kernel, cached per sigma: both seam-path methods smooth many short
profiles with the same few widths."""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from numpy.typing import NDArray


@lru_cache(maxsize=64)
def gaussian_kernel(sigma: float) -> NDArray[np.float64]:
    """Weights over +-4 sigma (at least one tap each side), summing to 1."""
    radius = max(1, int(4.0 * sigma + 0.5))
    x = np.arange(-radius, radius + 1, dtype=np.float64)
    k = np.exp(-0.5 * (x / sigma) ** 2)
    out: NDArray[np.float64] = k / k.sum()
    return out
