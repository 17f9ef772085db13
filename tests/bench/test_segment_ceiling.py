"""bench.segment_ceiling's helpers: each truth's best mask, the share over 0.9, re-ranking."""

from __future__ import annotations

import numpy as np

from bench.segment_ceiling import best_ious, mask_iou, rank_by_truth, share_at


def _strip(x0: int, x1: int) -> np.ndarray:
    m = np.zeros((20, 40), bool)
    m[5:15, x0:x1] = True
    return m


def test_each_truth_takes_its_best_mask_and_none_gives_zero() -> None:
    truth = _strip(0, 20)
    near, off = _strip(0, 19), _strip(25, 40)
    assert mask_iou(truth, near) == 0.95 and mask_iou(truth, off) == 0.0
    assert best_ious([truth, off], [off, near]) == [0.95, 1.0]
    assert best_ious([truth], []) == [0.0]
    assert share_at([0.95, 0.89, 0.9]) == 2 / 3 and share_at([]) == 0.0


def test_ranking_by_truth_replaces_only_the_scores() -> None:
    results = [{"image_id": 1, "score": 0.9, "x": 1}, {"image_id": 2, "score": 0.2, "x": 2}]
    ranked = rank_by_truth(results, [0.3, 0.97])
    assert [r["score"] for r in ranked] == [0.3, 0.97]
    assert [r["x"] for r in ranked] == [1, 2] and results[0]["score"] == 0.9  # copies
