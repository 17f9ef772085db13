"""Seam segmentation benchmark: AP table and ms/image of the shipped model on a fresh synthetic
wrist set, what each stage adds, and torchvision's maskrcnn_resnet50_fpn at the same image size.

    python -m bench.run_all --only segment
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import models.seam  # noqa: F401  (OMP_WAIT_POLICY before torch)

BENCH_SEED = 77001  # differs from every training/validation/test seed of train_default
# 200, not 60: AP at IoU 0.9 differs most between whole seams (~0.91) and partly cleaned ones
# (~0.3), and 60 images drew 3 partly cleaned seams of 48 (the generator's rate is 12 %), so
# that set gave AP90 0.901 where 500 fresh images (seeds 9090, 5151, 5252) gave 0.80-0.84
BENCH_N = 200


def _resnet50_ms(width: int, height: int, threads: int, repeats: int = 3) -> float:
    """torchvision's reference Mask R-CNN (R50-FPN, random weights) at the image size, on
    ``threads`` torch threads (the thread count is restored after)."""
    import torch
    from torchvision.models.detection import maskrcnn_resnet50_fpn

    model = maskrcnn_resnet50_fpn(weights=None, weights_backbone=None, num_classes=2).eval()
    # its own transform would rescale to 800 px; keep the wrist camera's size for a fair number
    model.transform.min_size = (min(width, height),)
    model.transform.max_size = max(width, height)
    x = [torch.rand(3, height, width)]
    before = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        with torch.no_grad():
            model(x)
            t0 = time.perf_counter()
            for _ in range(repeats):
                model(x)
        return 1000 * (time.perf_counter() - t0) / repeats
    finally:
        torch.set_num_threads(before)


def bench_set() -> Path:
    """The bench's wrist set, rendered once and cached under the git-ignored runs/, keyed by
    seed and size."""
    from datasets.synthetic.wrist_set import write_wrist_set

    runs = Path(__file__).resolve().parents[1] / "runs"
    data = runs / f"bench_segment_data_{BENCH_SEED}_{BENCH_N}"
    if not (data / "annotations.json").is_file():
        write_wrist_set(data, n=BENCH_N, seed=BENCH_SEED)
    return data


def bench_data(images: int) -> dict[str, Any]:
    """What the bench's set is, for a result's "data"."""
    return {"generator": "datasets.synthetic.wrist_set", "seed": BENCH_SEED, "images": images}


def main(out_dir: Path) -> dict[str, Any]:
    import torch

    from models.seam.data import load_dataset
    from models.seam.evaluate import evaluate_segmenter
    from models.seam.infer import DEFAULT_WEIGHTS, SeamSegmenter

    runs = Path(__file__).resolve().parents[1] / "runs"
    ds = load_dataset(bench_set())
    seg = SeamSegmenter.load(DEFAULT_WEIGHTS)
    seg.use_threads(2)  # the target's 2 cores (ONNX Runtime's; torch keeps one)
    full = evaluate_segmenter(seg, ds, out_dir=runs / "bench_segment_eval")
    rough = evaluate_segmenter(seg, ds, refine=False)
    one = evaluate_segmenter(seg, ds, passes=1)
    w, h = ds.samples[0].width, ds.samples[0].height
    return {
        "weights": str(DEFAULT_WEIGHTS),
        "data": bench_data(len(ds)),
        "segm": full["segm"],
        "segm_by_kind": full["segm_by_kind"],
        "mean_iou": full["mean_iou"],
        "iou_0.90_share": full["iou_0.90_share"],
        "false_positive_images": full["false_positive_images"],
        "negatives": full["negatives"],
        "ms_per_image": full["ms_per_image"],
        "stages": {
            "detector_only": {"segm": rough["segm"], "ms_per_image": rough["ms_per_image"]},
            "refine_1_pass": {"segm": one["segm"], "ms_per_image": one["ms_per_image"]},
            "refine_2_passes": {"segm": full["segm"], "ms_per_image": full["ms_per_image"]},
        },
        # the reference figure was taken on both cores, as ours is
        "torchvision_maskrcnn_resnet50_fpn_ms": _resnet50_ms(w, h, threads=2),
        "torchvision_maskrcnn_resnet50_fpn_ms_1_thread": _resnet50_ms(w, h, threads=1),
        "image_size": [w, h],
        "threads": {"onnx_runtime": seg.threads, "torch": torch.get_num_threads()},
    }
