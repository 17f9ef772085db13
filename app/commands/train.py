"""seampath train — train the seam segmenter (Mask R-CNN detector + full-resolution refiner).

  seampath train --data DIR [DIR ...] [--val DIR] --out RUN_DIR [--init W] [--minutes M]
                 [--device auto|cpu|cuda] [--resume] [--config configs/train_seam.yaml]

Data sets: COCO, VIA or LabelMe JSON (detected from the content). RUN_DIR gets checkpoint.pt
(atomic, every few minutes; --resume continues it), log.csv, loss_curve.png, model.pt and
metrics.json (validation AP). Exit 1 if the loss becomes non-finite (the last good checkpoint
is kept). Under ``torchrun`` it trains with DDP, one process per GPU.
"""

from __future__ import annotations

import argparse
import sys


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--data",
        required=True,
        nargs="+",
        help="training data set directory (several: trained on together)",
    )
    parser.add_argument("--val", help="validation data set directory (metrics.json)")
    parser.add_argument("--out", required=True, help="run directory")
    parser.add_argument("--init", help="initial weights (a seampath checkpoint) to fine-tune")
    parser.add_argument("--minutes", type=float, default=30.0, help="training time budget")
    parser.add_argument("--device", default="auto", choices=["auto", "cpu", "cuda"])
    parser.add_argument("--resume", action="store_true", help="continue RUN_DIR/checkpoint.pt")
    parser.add_argument("--config", help="training recipe YAML (default: built-in CPU recipe)")
    parser.add_argument("--seed", type=int, help="override the config's seed")
    parser.add_argument("--threads", type=int, default=2, help="CPU threads for torch")
    parser.add_argument(
        "--freeze-backbone",
        action="store_true",
        help="train the detector's heads only (the default with --init)",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    import torch

    import models.seam  # noqa: F401  (sets OMP_WAIT_POLICY before torch starts; see there)
    from app.config import load_config
    from app.errors import InputError
    from app.io_utils import to_json
    from models.seam.train import NonFiniteLossError, TrainConfig, train

    if args.minutes <= 0:
        raise InputError(f"--minutes: expected a positive number, got {args.minutes}")
    torch.set_num_threads(max(1, args.threads))
    cfg = load_config(args.config, TrainConfig) if args.config else TrainConfig()
    updates = {}
    if args.seed is not None:
        updates["seed"] = args.seed
    if args.freeze_backbone:
        updates["freeze_backbone"] = True
    if updates:
        cfg = cfg.model_copy(update=updates)
    command = "seampath train " + " ".join(sys.argv[2:]) if len(sys.argv) > 2 else "seampath train"
    try:
        metrics = train(
            args.data,
            args.out,
            val=args.val,
            config=cfg,
            minutes=args.minutes,
            device=args.device,
            init=args.init,
            resume=args.resume,
            command=command,
            progress=not args.no_progress,
        )
    except NonFiniteLossError as exc:
        print(f"seampath train: error: {exc}", file=sys.stderr)
        return 1
    if metrics:
        print(
            to_json(
                {
                    k: metrics[k]
                    for k in (
                        "split",
                        "images",
                        "segm",
                        "mean_iou",
                        "false_positive_images",
                        "ms_per_image",
                    )
                }
            )
        )
    return 0
