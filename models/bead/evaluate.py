"""Per-point accuracy and IoU of bead labels against truth."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray


def label_metrics(pred: NDArray[np.uint8], truth: NDArray[np.uint8]) -> dict[str, float]:
    """accuracy, IoU of bead and of background, and their mean (mIoU)."""
    p, t = pred.astype(bool), truth.astype(bool)
    acc = float((p == t).mean())
    iou_b = float((p & t).sum() / max(1, (p | t).sum()))
    iou_0 = float((~p & ~t).sum() / max(1, (~p | ~t).sum()))
    return {
        "accuracy": acc,
        "iou_bead": iou_b,
        "iou_background": iou_0,
        "miou": (iou_b + iou_0) / 2,
    }


def evaluate_cache(model: object, paths: list) -> dict[str, float]:  # type: ignore[type-arg]
    """Mean metrics of the model and of the classical labels over cached feature files."""
    from models.bead.infer import predict_features

    rows_net, rows_cls = [], []
    model.eval()  # type: ignore[attr-defined]
    for p in paths:
        with np.load(p) as z:
            f = z["features"].astype(np.float32)
            y = z["labels"]
            c = z["classical"]
        pred = predict_features(f, model)
        pred[f[:, 8] > 0.5] = 0
        rows_net.append(label_metrics(pred, y))
        rows_cls.append(label_metrics(c, y))
    out = {}
    for name, rows in (("pointnet", rows_net), ("classical", rows_cls)):
        for k in rows[0]:
            vals = [r[k] for r in rows]
            out[f"{name}_{k}"] = float(np.mean(vals))
        out[f"{name}_accuracy_min"] = float(min(r["accuracy"] for r in rows))
    return out
