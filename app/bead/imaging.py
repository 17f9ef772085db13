"""Pictures of a bead plan: the part's height map with the bead and its path, and the height.

Left: the chart view (the part's principal plane) coloured by height above the fitted part
surface, the bead outline and the centerline from start (o) to end (x). Right: bead height
and width along the path with the grinding layers. Written as PNG with matplotlib (Agg).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from app.bead.geometry import CloudGeometry
from app.bead.height import grinding_layers
from app.bead.plan import BeadPlan, bead_mask_image
from app.io_utils import atomic_write


def plan_picture(
    path: str | os.PathLike[str],
    geom: CloudGeometry,
    labels: NDArray[np.uint8],
    plan: BeadPlan | None,
    title: str = "",
    max_cut_m: float = 0.5e-3,
) -> Path:
    # A bare Figure (no pyplot): no GUI backend is chosen or imported, and savefig renders
    # with Agg; pyplot's import alone was 0.15-0.3 s of a cold command (measured).
    from matplotlib.figure import Figure

    from app.bead.segment import residual_image

    r = geom.raster
    img = residual_image(geom) * 1e3
    extent = [r.lo[1] * 1e3, (r.lo[1] + r.px * r.shape[1]) * 1e3, r.lo[0] * 1e3,
              (r.lo[0] + r.px * r.shape[0]) * 1e3]  # fmt: skip
    fig = Figure(figsize=(13, 5.5))
    axes = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1.2, 1]})
    ax = axes[0]
    top = np.nanquantile(img, 0.995) if np.isfinite(img).any() else 1.0
    im = ax.imshow(
        img, origin="lower", extent=extent, cmap="viridis", vmin=-0.2, vmax=max(top, 0.3)
    )
    fig.colorbar(im, ax=ax, label="height above fitted part surface (mm)", shrink=0.8)
    mask = bead_mask_image(geom, labels)
    if mask.any():
        ax.contour(mask.astype(float), levels=[0.5], colors="white", linewidths=0.8,
                   origin="lower", extent=extent)  # fmt: skip
    if plan is not None:
        p = plan.chart_path * 1e3
        ax.plot(p[:, 1], p[:, 0], "r-", lw=1.5, label="centerline")
        ax.plot(p[0, 1], p[0, 0], "ro", ms=6)
        ax.plot(p[-1, 1], p[-1, 0], "rx", ms=8)
        ax.legend(loc="upper right", fontsize=8)
    ax.set_xlabel("v (mm)")
    ax.set_ylabel("u (mm)")
    ax.set_aspect("equal")
    ax.set_title(title or "bead in the part's chart")
    ax = axes[1]
    if plan is not None:
        s = np.concatenate(
            [[0], np.cumsum(np.linalg.norm(np.diff(plan.centerline_m, axis=0), axis=1))]
        )
        ax.plot(s * 1e3, plan.height_m * 1e3, "k-", label="bead height")
        for k, off in enumerate(grinding_layers(plan.height_m, max_cut_m)):
            ax.plot(s * 1e3, off * 1e3, "--", lw=0.8, label=f"after pass {k + 1}")
        ax2 = ax.twinx()
        ax2.plot(s * 1e3, plan.width_m * 1e3, color="tab:blue", alpha=0.4)
        ax2.set_ylabel("width (mm)", color="tab:blue")
        ax.set_xlabel("along the path (mm)")
        ax.set_ylabel("height (mm)")
        ax.set_title(
            f"length {plan.length_m * 1e3:.1f} mm, max height {plan.height_m.max() * 1e3:.2f} mm"
        )
        ax.legend(fontsize=7, loc="lower center")
    else:
        ax.text(0.5, 0.5, "no bead found", ha="center", va="center", transform=ax.transAxes)
    fig.subplots_adjust(left=0.05, right=0.95, bottom=0.1, top=0.93, wspace=0.28)

    def _write(tmp: Path) -> None:
        fig.savefig(tmp, dpi=90, format="png")

    return atomic_write(path, _write)
