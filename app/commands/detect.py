"""seampath detect — seam masks in wrist-camera images.

  seampath detect IMAGE... [--weights W] --out DIR

Writes DIR/<image stem>_seam<k>.png (255 = seam) for each detection at or above the model's
operating score threshold, and DIR/detections.json: COCO results (RLE masks, xywh boxes,
scores), one list over all images with ``file_name``. Exit 3 when no image shows a seam.
"""

from __future__ import annotations

import argparse

from app.commands import add_inference_threads


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("images", nargs="+", help="image files")
    parser.add_argument("--weights", help="model file (default models/weights/seam.pt)")
    parser.add_argument("--out", required=True, help="output directory")
    parser.add_argument("--device", default="cpu", choices=["auto", "cpu", "cuda"])
    add_inference_threads(parser)
    parser.add_argument("--min-score", type=float, help="override the operating threshold")


def run(args: argparse.Namespace) -> int:
    import time
    from pathlib import Path

    import numpy as np

    import models.seam  # noqa: F401  (sets OMP_WAIT_POLICY before torch starts; see there)
    from app.errors import NothingFoundError
    from app.io_utils import read_image, to_json, write_image, write_json
    from models.seam.data import encode_mask
    from models.seam.infer import SeamSegmenter

    images = [(Path(p), read_image(p)) for p in args.images]  # bad files fail before any work
    seg = SeamSegmenter.load(args.weights, device=args.device)
    seg.use_threads(args.threads)
    thr = seg.score_threshold if args.min_score is None else args.min_score
    out = Path(args.out)
    results, summary = [], []
    for image_id, (path, image) in enumerate(images, start=1):
        t0 = time.perf_counter()
        dets = [d for d in seg.predict(image) if d.score >= thr]
        ms = 1000 * (time.perf_counter() - t0)
        for k, d in enumerate(dets):
            write_image(out / f"{path.stem}_seam{k}.png", d.mask.astype(np.uint8) * 255)
            x1, y1, x2, y2 = d.box
            results.append(
                {
                    "image_id": image_id,
                    "file_name": path.name,
                    "category_id": 1,
                    "segmentation": encode_mask(d.mask),
                    "score": round(d.score, 5),
                    "bbox": [x1, y1, x2 - x1, y2 - y1],
                }
            )
        summary.append({"file_name": path.name, "seams": len(dets), "ms": round(ms, 1)})
    write_json(out / "detections.json", results)
    if not results:
        raise NothingFoundError(f"no seam found in {len(images)} image(s)")
    print(to_json({"images": summary, "detections": str(out / "detections.json")}))
    return 0
