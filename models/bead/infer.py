"""Label a cloud's points with the bead PointNet (or the classical segmenter)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from models.bead.features import PointFeatures

DEFAULT_WEIGHTS = "models/weights/bead.pt"


CHUNK = 4096  # points per forward pass: the subset size the network was trained on


def predict_features(
    features: NDArray[np.float32], model: object, seed: int = 0
) -> NDArray[np.uint8]:
    """Argmax labels for every row of ``features`` (N, F).

    The points are shuffled and labelled in random subsets of CHUNK, the size seen in
    training: the global max-pool summarises whatever set it is given, and over a whole
    cloud (6x more points, more extremes) it drifts from what the head learned (measured:
    whole-cloud passes scored 91.5 % where 4,096-point subsets scored ~99 %).
    """
    import torch

    n = len(features)
    order = np.random.default_rng(seed).permutation(n)
    n_chunks = max(1, int(np.ceil(n / CHUNK)))
    pad = n_chunks * CHUNK - n
    idx = np.concatenate([order, order[:pad]]) if pad else order
    x = torch.from_numpy(
        np.ascontiguousarray(features[idx].reshape(n_chunks, CHUNK, -1).transpose(0, 2, 1))
    )
    with torch.inference_mode():
        pred = model(x).argmax(1).reshape(-1).numpy()  # type: ignore[operator]
    labels = np.zeros(n, dtype=np.uint8)
    labels[order] = pred[:n]
    return labels


def pointnet_labels(pf: PointFeatures, model: object) -> NDArray[np.uint8]:
    """PointNet labels for every point of the cloud, in input order."""
    labels = predict_features(pf.features, model)
    # Outliers and points off the part are never bead: the network may not have seen enough
    # of them to learn it, and the contract is clear about them.
    labels[pf.geometry.outlier] = 0
    return labels


def segment_points(
    points: NDArray[np.float64], weights: str | None = DEFAULT_WEIGHTS, method: str = "pointnet"
) -> tuple[NDArray[np.uint8], PointFeatures, str]:
    """Labels (uint8, 1 = bead) in input order, the features, and which segmenter decided.

    ``method="pointnet"`` falls back to the geometric labels when the network finds almost
    no bead where the geometry shows one (see ``fallback_needed``); the third value then
    reads "classical (fallback)".
    """
    from models.bead.features import compute_features

    pf = compute_features(points)
    if method == "classical":
        return pf.classical.copy(), pf, "classical"
    import torch

    from models.bead.build import load_weights

    torch.set_num_threads(1)  # 2 threads spin-wait on the shared CPU: 25x slower (measured)
    model = load_weights(weights or DEFAULT_WEIGHTS)
    labels = pointnet_labels(pf, model)
    if fallback_needed(labels, pf.classical):
        return pf.classical.copy(), pf, "classical (fallback)"
    return labels, pf, "pointnet"


def fallback_needed(pointnet: NDArray[np.uint8], classical: NDArray[np.uint8]) -> bool:
    """True when the PointNet finds under 30 % of the bead the geometry shows.

    The network was trained on synthetic clouds; on real scans unlike them its features are
    out of distribution (measured bead-point ratios PointNet/geometric: corner scan 0.0003 —
    9 points where the geometry shows a 280 mm bead —, tube-foot scan 0.27, flat plates 0.68
    and 0.81), and the geometric segmenter is the safer answer. On 8 synthetic clouds the
    ratio was 0.48-0.98 (below 1 where the geometric one over-segments), so it does not fire.
    """
    n_net, n_geo = int(pointnet.sum()), int(classical.sum())
    return n_geo >= 200 and n_net < 0.3 * n_geo
