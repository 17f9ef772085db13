"""What each image degradation costs the shipped seam model: the same fresh scenes imaged four
ways (``datasets.synthetic.wrist_set.IMAGE_QUALITIES``: as drawn; without JPEG; also with the
optics' blur fixed at 0.5 px; without sensor noise and at the nominal exposure too), each
evaluated as the segment bench evaluates its set. A study, not an acceptance figure: run it by
name (``python -m bench.run_all --only segment_quality``, 177 s on 2 cores).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import models.seam  # noqa: F401  (OMP_WAIT_POLICY before torch)

STUDY_SEED = 77002  # differs from every training/validation/test seed and from the bench's
STUDY_N = 150


def main(out_dir: Path) -> dict[str, Any]:
    from datasets.synthetic.wrist_set import IMAGE_QUALITIES, write_wrist_set
    from models.seam.data import load_dataset
    from models.seam.evaluate import evaluate_segmenter
    from models.seam.infer import DEFAULT_WEIGHTS, SeamSegmenter

    runs = Path(__file__).resolve().parents[1] / "runs"
    seg = SeamSegmenter.load(DEFAULT_WEIGHTS)
    seg.use_threads(2)
    by_quality: dict[str, Any] = {}
    for quality in IMAGE_QUALITIES:
        data = runs / f"segment_quality_data_{STUDY_SEED}_{STUDY_N}_{quality}"
        if not (data / "annotations.json").is_file():
            write_wrist_set(data, n=STUDY_N, seed=STUDY_SEED, quality=quality)
        m = evaluate_segmenter(seg, load_dataset(data))
        by_quality[quality] = {
            "segm": m["segm"],
            "segm_by_kind": m["segm_by_kind"],
            "mean_iou": m["mean_iou"],
            "iou_0.90_share": m["iou_0.90_share"],
            "iou_0.90_by_width": m["iou_0.90_by_width"],
            "false_positive_images": m["false_positive_images"],
            "negatives": m["negatives"],
        }
    return {
        "weights": str(DEFAULT_WEIGHTS),
        "data": {
            "generator": "datasets.synthetic.wrist_set",
            "seed": STUDY_SEED,
            "images": STUDY_N,
        },
        "by_quality": by_quality,
    }
