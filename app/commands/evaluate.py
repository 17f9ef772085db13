"""seampath evaluate — COCO mask AP of a seam model on a labelled data set.

  seampath evaluate --data DIR [--weights W] [--out FILE] [--device cpu]

Prints JSON: images, segm {AP, AP50, AP75, at_iou {"0.50" … "0.90"}}, mean_iou (matched
seams), iou_0.90_by_width (per width bin, the share of seams whose mask reaches IoU 0.9),
false_positive_images (negatives with a detection at the operating threshold), ms_per_image.
Writes the same to --out (default RUN metrics beside it), overlays of the worst images to
<out dir>/overlays and each labelled seam's image, best IoU and mean width to
<out dir>/seams.json.
"""

from __future__ import annotations

import argparse

from app.commands import add_inference_threads


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--data", required=True, help="data set directory (COCO, VIA, LabelMe)")
    parser.add_argument("--weights", help="model file (default models/weights/seam.pt)")
    parser.add_argument("--out", help="metrics JSON file to write (overlays beside it)")
    parser.add_argument("--device", default="cpu", choices=["auto", "cpu", "cuda"])
    add_inference_threads(parser)
    parser.add_argument("--worst", type=int, default=8, help="overlays of this many worst images")
    parser.add_argument("--no-refine", action="store_true", help="detector masks only")


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    import models.seam  # noqa: F401  (sets OMP_WAIT_POLICY before torch starts; see there)
    from app.io_utils import to_json, write_json
    from models.seam.data import load_dataset
    from models.seam.evaluate import evaluate_segmenter
    from models.seam.infer import SeamSegmenter

    dataset = load_dataset(args.data)
    seg = SeamSegmenter.load(args.weights, device=args.device)
    seg.use_threads(args.threads)
    out_dir = Path(args.out).parent if args.out else None
    metrics = evaluate_segmenter(
        seg, dataset, out_dir=out_dir, worst=args.worst, refine=False if args.no_refine else None
    )
    if args.out:
        write_json(args.out, metrics)
    print(to_json(metrics))
    return 0
