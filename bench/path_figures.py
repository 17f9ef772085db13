"""Figures of the path benchmark's worst masks (bench_path only): where a path strays.

One PNG per mask: the whole mask with the true centerline (green), the path (red) and the
truth's points more than 1.5 px from the path (yellow), beside a zoom on the worst point.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import NDArray


def write_worst(
    out_dir: Path,
    tag: str,
    index: int,
    mask: NDArray[np.uint8],
    truth_middle: NDArray[np.float64],
    path: NDArray[np.float64],
    dist: NDArray[np.float64],
    zoom_px: float = 30.0,
) -> Path:
    """Write ``out_dir/path_worst_<tag>_<index>.png`` and return its path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    worst = truth_middle[int(np.argmax(dist))]
    fig, axes = plt.subplots(1, 2, figsize=(14, 6))
    for ax, zoom in zip(axes, (False, True), strict=True):
        ax.imshow(mask, cmap="gray", interpolation="nearest")
        ax.plot(truth_middle[:, 0], truth_middle[:, 1], "g-", lw=1, label="truth (middle 90 %)")
        ax.plot(path[:, 0], path[:, 1], "r-", lw=1, label="path")
        off = truth_middle[dist > 1.5]
        ax.plot(off[:, 0], off[:, 1], "y.", ms=3, label="> 1.5 px off")
        if zoom:
            ax.set_xlim(worst[0] - zoom_px, worst[0] + zoom_px)
            ax.set_ylim(worst[1] + zoom_px, worst[1] - zoom_px)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[0].set_title(f"{tag} mask {index}: max {float(dist.max()):.2f} px")
    axes[1].set_title(f"at ({worst[0]:.1f}, {worst[1]:.1f})")
    fig.tight_layout()
    out = Path(out_dir) / f"path_worst_{tag}_{index}.png"
    fig.savefig(out, dpi=70)
    plt.close(fig)
    return out
