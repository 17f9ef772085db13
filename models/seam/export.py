"""Turn a training checkpoint into shippable weights (float16, no optimizer state).

    python -m models.seam.export runs/seam/checkpoint.pt models/weights/seam.pt

Used for a fallback model from a run still in progress; ``train`` writes RUN_DIR/model.pt in
the same form at the end of a run.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import models.seam  # noqa: F401  (OMP_WAIT_POLICY before torch)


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


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("checkpoint")
    parser.add_argument("out")
    args = parser.parse_args(argv)
    from app.errors import InputError

    try:
        print(export_weights(args.checkpoint, args.out))
    except InputError as exc:
        print(f"export: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
