"""Where the shipped seam model's AP at IoU 0.9 is lost: its ranking or its masks' cut.

On the bench's set (bench/bench_segment.py: 200 images, seed 77001), three figures beside the
AP as scored: (1) the AP with every detection ranked by its true IoU instead of its score (what
a perfect confidence would give: the ranking's share of the loss); (2) AP and the share of seams
reaching IoU 0.9 with the refined map cut at other fixed values (``RefinerConfig.threshold``);
(3) that share with each seam's mask taken at whichever of those cuts suits it best (an oracle:
a per-seam width correction could win at most this). What neither ranking nor the cut wins is
the masks' shape. A study, not an acceptance figure: run it by name
(``python -m bench.run_all --only segment_ceiling``, 91 s on 2 cores).
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

import models.seam  # noqa: F401  (OMP_WAIT_POLICY before torch)

CUTS = (0.3, 0.45, 0.6)  # the shipped cut (0.45) and one on either side


def mask_iou(a: np.ndarray, b: np.ndarray) -> float:
    union = int(np.logical_or(a, b).sum())
    return float(np.logical_and(a, b).sum()) / union if union else 0.0


def best_ious(truths: list[np.ndarray], masks: list[np.ndarray]) -> list[float]:
    """Each truth's best IoU with any of ``masks`` (0 without masks)."""
    return [max((mask_iou(t, m) for m in masks), default=0.0) for t in truths]


def share_at(ious: list[float], iou: float = 0.9) -> float:
    return float(np.mean(np.asarray(ious) >= iou)) if ious else 0.0


def rank_by_truth(results: list[dict[str, Any]], true_iou: list[float]) -> list[dict[str, Any]]:
    """The same detections, each scored by its true IoU (ties keep their old order)."""
    return [dict(r, score=float(v)) for r, v in zip(results, true_iou, strict=True)]


def _predict_all(seg: Any, samples: list[Any]) -> tuple[list[dict[str, Any]], list[float], Any]:
    """COCO results, each detection's true IoU (its best truth), and per image the confident
    masks' best IoU per truth."""
    from app.io_utils import read_image
    from models.seam.evaluate import coco_result

    results: list[dict[str, Any]] = []
    det_iou: list[float] = []
    per_seam: list[tuple[bool, float]] = []
    for s in samples:
        dets = seg.predict(read_image(s.path))
        truths = [g.astype(bool) for g in s.masks()]
        results += [coco_result(s.image_id, d) for d in dets]
        det_iou += [max(best_ious([d.mask], truths), default=0.0) for d in dets]
        confident = [d.mask for d in dets if d.score >= seg.score_threshold]
        per_seam += [(bool(s.partly_cleaned), v) for v in best_ious(truths, confident)]
    return results, det_iou, per_seam


def main(out_dir: Path) -> dict[str, Any]:
    from bench.bench_segment import bench_data, bench_set
    from models.seam.data import load_dataset
    from models.seam.evaluate import segm_by_kind, segm_summary
    from models.seam.infer import DEFAULT_WEIGHTS, SeamSegmenter

    ds = load_dataset(bench_set())
    gt = ds.coco_ground_truth()
    kinds = {s.image_id: s.partly_cleaned for s in ds.samples}
    seg = SeamSegmenter.load(DEFAULT_WEIGHTS)
    seg.use_threads(2)
    shipped_cut = seg.refiner_cfg.threshold

    def ap90(results: list[dict[str, Any]]) -> dict[str, float]:
        by_kind = segm_by_kind(gt, results, kinds)
        return {
            "all": segm_summary(gt, results)["at_iou"]["0.90"],
            **{k: v["at_iou"]["0.90"] for k, v in by_kind.items()},
        }

    by_cut: dict[str, Any] = {}
    seams_by_cut: dict[float, list[tuple[bool, float]]] = {}
    for cut in sorted({*CUTS, shipped_cut}):
        seg.refiner_cfg = replace(seg.refiner_cfg, threshold=cut)
        results, det_iou, per_seam = _predict_all(seg, ds.samples)
        seams_by_cut[cut] = per_seam
        entry: dict[str, Any] = {
            "AP90": ap90(results),
            "iou_0.90_share": {
                k: share_at([v for p, v in per_seam if p == want])
                for k, want in (("whole_seams", False), ("partly_cleaned", True))
            },
        }
        if cut == shipped_cut:
            entry["AP90_ranked_by_true_iou"] = ap90(rank_by_truth(results, det_iou))
        by_cut[f"{cut:g}"] = entry
    seg.refiner_cfg = replace(seg.refiner_cfg, threshold=shipped_cut)
    best = np.max([[v for _, v in seams_by_cut[c]] for c in seams_by_cut], axis=0)
    partly = np.array([p for p, _ in seams_by_cut[shipped_cut]])
    return {
        "weights": str(DEFAULT_WEIGHTS),
        "data": bench_data(len(ds)),
        "shipped_cut": shipped_cut,
        "by_cut": by_cut,
        "iou_0.90_share_best_cut_per_seam": {
            "whole_seams": share_at(list(best[~partly])),
            "partly_cleaned": share_at(list(best[partly])),
        },
    }
