"""Label a cloud's points with the bead PointNet (or the classical segmenter)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from models.bead.features import PointFeatures

DEFAULT_WEIGHTS = "models/weights/bead.pt"


def pointnet_labels(pf: PointFeatures, model: object, chunk: int = 200_000) -> NDArray[np.uint8]:
    """Argmax labels for every point (one forward pass: the global max sees the whole cloud)."""
    import torch

    x = torch.from_numpy(np.ascontiguousarray(pf.features.T))[None]
    with torch.inference_mode():
        logits = model(x)[0]  # type: ignore[operator]
    labels = logits.argmax(0).numpy().astype(np.uint8)
    # Outliers and points off the part are never bead: the network may not have seen enough
    # of them to learn it, and the contract is clear about them.
    labels[pf.geometry.outlier] = 0
    del chunk
    return labels


def segment_points(
    points: NDArray[np.float64], weights: str | None = DEFAULT_WEIGHTS, method: str = "pointnet"
) -> tuple[NDArray[np.uint8], PointFeatures]:
    """Labels (uint8, 1 = bead) in input order and the features they were computed from."""
    from models.bead.features import compute_features

    pf = compute_features(points)
    if method == "classical":
        return pf.classical.copy(), pf
    import torch

    from models.bead.build import load_weights

    torch.set_num_threads(1)  # 2 threads spin-wait on the shared CPU: 25x slower (measured)
    model = load_weights(weights or DEFAULT_WEIGHTS)
    return pointnet_labels(pf, model), pf
