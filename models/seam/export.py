"""Turn a training checkpoint into shippable weights (float16, no optimizer state).

    python -m models.seam.export runs/seam/checkpoint.pt models/weights/seam.pt [--int8-data SET ...]

Used for a fallback model from a run still in progress; ``train`` writes RUN_DIR/model.pt in
the same form at the end of a run.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import numpy as np

import models.seam  # noqa: F401  (OMP_WAIT_POLICY before torch)
from app.errors import InputError
from models.seam.refine import RefinerConfig


def export_weights(
    checkpoint: str | Path, out: str | Path, *, inference: dict[str, Any] | None = None
) -> Path:
    """Shippable copy of ``checkpoint``; ``inference`` settings replace the stored ones."""
    from models.seam.checkpoint import half_state, load_checkpoint, save_checkpoint

    ckpt = load_checkpoint(checkpoint)
    payload = {k: v for k, v in ckpt.items() if k != "train"}
    if inference:
        config = dict(payload.get("config") or {})
        config["inference"] = {**config.get("inference", {}), **inference}
        payload["config"] = config
    payload["model"] = half_state(payload["model"])
    if payload.get("refiner"):
        payload["refiner"] = half_state(payload["refiner"])
    return save_checkpoint(out, payload)


def calibration_crops(
    data: list[Path], n: int = 96, seed: int = 0, cfg: RefinerConfig | None = None
) -> np.ndarray:
    """``n`` refiner crops (uint8 [n, H, L, 3]) drawn as training draws them (along seams and
    along the images' own straight edges) from the images of ``data`` (labelled sets)."""
    from app.io_utils import read_image
    from models.seam.data import load_datasets
    from models.seam.refine import line_axes, training_crop

    samples = load_datasets(data).samples
    rng = np.random.default_rng(seed)
    crops = []
    for k in rng.permutation(len(samples))[:n]:
        s = samples[int(k)]
        image = read_image(s.path)
        crops.append(
            training_crop(image, s.masks(), rng, cfg or RefinerConfig(), line_axes(image), 0.3)[0]
        )
    return np.stack(crops)


def add_int8_refiner(weights: str | Path, crops: np.ndarray, out: str | Path | None = None) -> Path:
    """Store an int8 export of ``weights``' refiner in it (or in ``out``), calibrated on
    ``crops``; inference runs it through ONNX Runtime (``inference.refiner_int8``)."""
    import torch

    from models.seam.checkpoint import load_checkpoint, save_checkpoint
    from models.seam.infer import SeamSegmenter
    from models.seam.onnx_runtime import quantize_refiner, state_digest

    ckpt = load_checkpoint(weights)
    seg = SeamSegmenter.from_checkpoint(ckpt, weights)
    if seg.refiner is None:
        raise InputError(f"{weights}: expected a checkpoint with a refiner, it has none")
    model = quantize_refiner(seg.refiner, crops)
    ckpt["refiner_int8"] = {
        "onnx": torch.frombuffer(bytearray(model), dtype=torch.uint8),
        "of": state_digest(seg.refiner),
    }
    return save_checkpoint(out or weights, ckpt)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("checkpoint")
    parser.add_argument("out")
    parser.add_argument(
        "--int8-data",
        nargs="+",
        type=Path,
        help="labelled sets to calibrate an int8 refiner on (stored in OUT)",
    )
    args = parser.parse_args(argv)
    try:
        out = export_weights(args.checkpoint, args.out)
        if args.int8_data:
            from models.seam.infer import SeamSegmenter

            cfg = SeamSegmenter.load(out).refiner_cfg  # crops of the size this refiner sees
            add_int8_refiner(out, calibration_crops(args.int8_data, cfg=cfg))
        print(out)
    except InputError as exc:
        print(f"export: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
