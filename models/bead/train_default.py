"""`make train-bead`: the shipped bead PointNet, reproducibly, on the CPU.

  nice -n 10 .venv/bin/python -m models.bead.train_default [--minutes 15]

Synthetic clouds of set seed 11 (160, training) and 12 (30, validation) are analysed into
runs/bead_cache (reused when present), the PointNet is trained for the time budget, and
models/weights/bead.pt is written with its manifest bead.json (architecture, command, data
seeds, metrics on the validation clouds for the PointNet and the classical segmenter, sha256).
"""

from __future__ import annotations

import argparse
import hashlib
import sys
from pathlib import Path

TRAIN_SEED, VAL_SEED = 11, 12
N_TRAIN, N_VAL = 160, 30


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--minutes", type=float, default=12.0)
    parser.add_argument("--cache", type=Path, default=Path("runs/bead_cache"))
    parser.add_argument("--out", type=Path, default=Path("models/weights"))
    parser.add_argument("--n-train", type=int, default=N_TRAIN)
    args = parser.parse_args(argv)

    from app.io_utils import write_json
    from models.bead.dataset import build_cache
    from models.bead.train import TrainConfig, train

    val = build_cache(args.cache / "val", N_VAL, VAL_SEED)
    tr = build_cache(args.cache / "train", args.n_train, TRAIN_SEED)
    run_dir = Path("runs/bead_train")
    cfg = TrainConfig(minutes=args.minutes)
    result = train(tr, val, run_dir, cfg)
    args.out.mkdir(parents=True, exist_ok=True)
    weights = args.out / "bead.pt"
    weights.write_bytes((run_dir / "bead.pt").read_bytes())
    digest = hashlib.sha256(weights.read_bytes()).hexdigest()
    from models.bead.build import load_weights
    from models.bead.features import N_FEATURES

    model = load_weights(str(weights))
    manifest = {
        "architecture": "BeadPointNet (PointNet segmentation: per-point MLP "
        f"{N_FEATURES}-{model.config['local']}-{model.config['local']}, global "
        f"{model.config['local']}-128-{model.config['global_']} max-pooled, head "
        f"{model.config['local'] + model.config['global_']}-128-64-2; BatchNorm, ReLU); "
        "input: 12 per-point geometric features (models/bead/features.py); inference in "
        "4,096-point random subsets (models/bead/infer.py)",
        "config": model.config,
        "in_features": N_FEATURES,
        "parameters": sum(p.numel() for p in model.parameters()),
        "command": "nice -n 10 .venv/bin/python -m models.bead.train_default "
        + " ".join(argv if argv is not None else sys.argv[1:]),
        "data": {
            "generator": "datasets.synthetic.bead_scene.make_bead_scene",
            "train_set_seed": TRAIN_SEED,
            "train_clouds": args.n_train,
            "val_set_seed": VAL_SEED,
            "val_clouds": N_VAL,
        },
        "train": {
            "minutes": cfg.minutes,
            "batch": cfg.batch,
            "points": cfg.points,
            "lr": cfg.lr,
            "threads": cfg.threads,
            "steps": result["steps_total"],
            "best_step": result["step"],
            "seconds": result["train_seconds"],
        },
        "metrics_val": {k: v for k, v in result.items() if k.startswith(("pointnet", "classical"))},
        "bytes": weights.stat().st_size,
        "sha256": digest,
    }
    write_json(args.out / "bead.json", manifest)
    print({k: round(v, 5) for k, v in manifest["metrics_val"].items()})
    return 0


if __name__ == "__main__":
    sys.exit(main())
