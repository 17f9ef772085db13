"""Seam segmentation on an independent renderer: the shipped model, zero-shot, on a wrist set
drawn by ``datasets.synthetic.alt_wrist`` (not our scene/ray-caster) — the proxy for issue 3's
hidden wrist set (its gate: AP50 >= 0.90 zero-shot).

    python -m bench.run_all --only segment_alt      (once registered in run_all.BENCHMARKS)
    python -c "from pathlib import Path; import bench.bench_segment_alt as b; print(b.main(Path('bench/results')))"

Besides the COCO table it breaks the result down per foil and per flash width, from the same
predictions (recorded while the evaluator runs, so nothing is predicted twice for it).
"""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Any

import numpy as np

import models.seam  # noqa: F401  (OMP_WAIT_POLICY before torch)

BENCH_SEED = 1
BENCH_N = 60
ROOT = Path(__file__).resolve().parents[1]


class _Recording:
    """A segmenter that remembers every prediction by image content (for the breakdown)."""

    def __init__(self, segmenter: Any) -> None:
        self.segmenter = segmenter
        self.seen: dict[str, list[Any]] = {}

    @property
    def score_threshold(self) -> float:
        return float(self.segmenter.score_threshold)

    def predict(self, image: np.ndarray, **kwargs: Any) -> list[Any]:
        dets = self.segmenter.predict(image, **kwargs)
        self.seen[hashlib.sha1(image.tobytes()).hexdigest()] = dets
        return dets


def _iou(a: np.ndarray, b: np.ndarray) -> float:
    union = np.logical_or(a, b).sum()
    return float(np.logical_and(a, b).sum() / union) if union else 0.0


def _breakdown(
    rec: _Recording, ds: Any, images: dict[int, dict[str, Any]], look_key: str | None = None
) -> dict[str, Any]:
    """Per foil and per width band (and per flash look, the images' ``look_key`` field): seams,
    found (IoU >= 0.5), mean IoU, negatives flagged."""
    from app.io_utils import read_image

    groups: dict[str, dict[str, list[float]]] = {}
    per_image = []
    for s in ds.samples:
        info = images[s.image_id]
        dets = rec.seen[hashlib.sha1(read_image(s.path).tobytes()).hexdigest()]
        confident = [d.mask for d in dets if d.score >= rec.score_threshold]
        gts = s.masks()
        best = (
            max((_iou(gts[0].astype(bool), m) for m in confident), default=0.0) if len(gts) else -1
        )
        w = info.get("flash_width_mm", 0.0)
        band = (
            "negative" if not len(gts) else ("w<3mm" if w < 3 else "w3-4mm" if w < 4 else "w>=4mm")
        )
        keys = [f"foil:{info['colour']}", f"width:{band}"]
        if look_key is not None and len(gts):
            keys.append(f"look:{info[look_key]}")
        for key in keys:
            g = groups.setdefault(key, {"iou": [], "flagged": []})
            if len(gts):
                g["iou"].append(best)
            else:
                g["flagged"].append(float(bool(confident)))
        per_image.append(
            {
                "file": s.file_name,
                "colour": info["colour"],
                "width_mm": round(w, 2),
                "px_per_mm": round(1 / info["mm_per_px"], 2),
                "iou": round(best, 3),
                "detections": len(confident),
                "top_score": round(max((d.score for d in dets), default=0.0), 3),
            }
        )
    table = {}
    for key, g in sorted(groups.items()):
        iou = np.asarray(g["iou"])
        table[key] = {
            "seams": len(iou),
            "found": int((iou >= 0.5).sum()),
            "mean_iou_all": round(float(iou.mean()), 3) if len(iou) else None,
            "negatives": len(g["flagged"]),
            "negatives_flagged": int(sum(g["flagged"])),
        }
    per_image.sort(key=lambda r: r["iou"] if r["iou"] >= 0 else 1.0 - r["detections"])
    return {"groups": table, "worst": per_image[:10]}


def scores(full: dict[str, Any], seg: Any) -> dict[str, Any]:
    """The figures a zero-shot bench reports from ``evaluate_segmenter``'s result."""
    import torch

    return {
        "segm": full["segm"],
        "AP50": full["segm"]["AP50"],
        "AP75": full["segm"]["AP75"],
        "AP90": full["segm"]["at_iou"]["0.90"],
        "mean_iou": full["mean_iou"],
        "matched_seams": full["matched_seams"],
        "missed_seams": full["missed_seams"],
        "negatives": full["negatives"],
        "false_positive_images": full["false_positive_images"],
        "ms_per_image": full["ms_per_image"],
        "threads": {"onnx_runtime": seg.threads, "torch": torch.get_num_threads()},
    }


def main(out_dir: Path) -> dict[str, Any]:
    from app.io_utils import read_json
    from datasets.synthetic.alt_wrist import write_alt_wrist_set
    from models.seam.data import load_dataset
    from models.seam.evaluate import evaluate_segmenter
    from models.seam.infer import DEFAULT_WEIGHTS, SeamSegmenter

    # images and overlays under the git-ignored runs/ (out_dir, bench/results, gets the JSON)
    data = ROOT / "runs" / "bench_segment_alt_data"
    if not (data / "annotations.json").is_file():
        write_alt_wrist_set(data, n=BENCH_N, seed=BENCH_SEED)
    ds = load_dataset(data)
    images = {im["id"]: im for im in read_json(data / "annotations.json")["images"]}
    seg = SeamSegmenter.load(DEFAULT_WEIGHTS)
    seg.use_threads(2)  # the target's 2 cores (ONNX Runtime's; torch keeps one)
    rec = _Recording(seg)
    full = evaluate_segmenter(rec, ds, out_dir=ROOT / "runs" / "bench_segment_alt_eval")
    return {
        "weights": str(DEFAULT_WEIGHTS),
        "data": {
            "generator": "datasets.synthetic.alt_wrist",
            "seed": BENCH_SEED,
            "images": len(ds),
        },
        **scores(full, seg),
        "breakdown": _breakdown(rec, ds, images),
        "overlays": str(ROOT / "runs" / "bench_segment_alt_eval" / "overlays"),
    }
