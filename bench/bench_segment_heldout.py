"""Seam segmentation on the held-out renderer: the shipped model, zero-shot, on a wrist set drawn
by ``bench.heldout_wrist`` — written apart from both training renderers and never trained on,
so it measures what the alt renderer no longer can since the model learnt it (issue 3's hidden
set gate: AP50 >= 0.90 zero-shot).

    python -m bench.run_all --only segment_heldout

Besides the COCO table: per foil, per flash width and per flash look (plain paint or a lit
bead), from the same predictions.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import models.seam  # noqa: F401  (OMP_WAIT_POLICY before torch)
from bench.bench_segment_alt import _breakdown, _Recording, scores

BENCH_SEED = 1
BENCH_N = 100
ROOT = Path(__file__).resolve().parents[1]


def main(out_dir: Path) -> dict[str, Any]:
    from app.io_utils import read_json
    from bench.heldout_wrist import write_heldout_set
    from models.seam.data import load_dataset
    from models.seam.evaluate import evaluate_segmenter
    from models.seam.infer import DEFAULT_WEIGHTS, SeamSegmenter

    data = ROOT / "runs" / "bench_segment_heldout_data"
    info = read_json(data / "annotations.json") if (data / "annotations.json").is_file() else None
    if info is None or len(info["images"]) != BENCH_N or info["info"].get("seed") != BENCH_SEED:
        write_heldout_set(data, n=BENCH_N, seed=BENCH_SEED)
        info = read_json(data / "annotations.json")
    ds = load_dataset(data)
    images = {im["id"]: im for im in info["images"]}
    seg = SeamSegmenter.load(DEFAULT_WEIGHTS)
    seg.use_threads(2)  # the target's 2 cores (ONNX Runtime's; torch keeps one)
    rec = _Recording(seg)
    full = evaluate_segmenter(rec, ds, out_dir=ROOT / "runs" / "bench_segment_heldout_eval")
    return {
        "weights": str(DEFAULT_WEIGHTS),
        "data": {"generator": "bench.heldout_wrist", "seed": BENCH_SEED, "images": len(ds)},
        **scores(full, seg),
        "breakdown": _breakdown(rec, ds, images, look_key="flash_look"),
        "overlays": str(ROOT / "runs" / "bench_segment_heldout_eval" / "overlays"),
    }
