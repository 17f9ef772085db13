"""Train the bead PointNet on cached synthetic features, on the CPU, for a time budget.

Each step draws B clouds and P random points of each (features rotated in the chart plane as
augmentation), cross-entropy on every point. AdamW with cosine decay over the time budget;
the model is checked on the validation clouds (whole clouds, every point) every few minutes
and the best one kept. A non-finite loss stops training.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from models.bead.dataset import FeatureSet


@dataclass
class TrainConfig:
    minutes: float = 12.0
    batch: int = 6
    points: int = 4096
    lr: float = 2e-3
    weight_decay: float = 1e-4
    seed: int = 0
    threads: int = 1  # 2 threads ran 25x slower on the shared, oversubscribed CPU (measured)
    eval_every_s: float = 240.0


def recalibrate_batchnorm(
    model: object, data: FeatureSet, cfg: TrainConfig, batches: int = 40
) -> None:
    """Recompute every BatchNorm's running statistics as a plain average over fresh batches.

    The momentum averages kept during training lagged the weights: in eval mode the model
    scored 95.7 % on batches it labelled 99.2 % in train mode (measured). A cumulative
    average over 40 batches after the weights are final closes that gap (val 95.4 -> 99.3 %).
    """
    import torch

    rng = np.random.default_rng(cfg.seed + 1)
    bns = [m for m in model.modules() if isinstance(m, torch.nn.BatchNorm1d)]  # type: ignore[attr-defined]
    for bn in bns:
        bn.reset_running_stats()
        bn.momentum = None
    model.train()  # type: ignore[attr-defined]
    with torch.no_grad():
        for _ in range(batches):
            x, _ = data.sample(rng, cfg.batch, cfg.points)
            model(torch.from_numpy(x))  # type: ignore[operator]
    for bn in bns:
        bn.momentum = 0.1
    model.eval()  # type: ignore[attr-defined]


def train(
    train_paths: list[Path], val_paths: list[Path], out_dir: Path, cfg: TrainConfig
) -> dict[str, Any]:
    import torch

    from models.bead.build import build_bead_pointnet, save_weights
    from models.bead.evaluate import evaluate_cache

    torch.set_num_threads(cfg.threads)
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    data = FeatureSet(train_paths)
    model = build_bead_pointnet()
    opt = torch.optim.AdamW(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    out_dir.mkdir(parents=True, exist_ok=True)
    budget = cfg.minutes * 60
    start = time.monotonic()
    last_eval = start
    step = 0
    best: dict[str, Any] = {"pointnet_accuracy": -1.0}
    history = []
    while True:
        elapsed = time.monotonic() - start
        if elapsed >= budget:
            break
        lr = cfg.lr * 0.5 * (1 + math.cos(math.pi * min(1.0, elapsed / budget)))
        for gr in opt.param_groups:
            gr["lr"] = lr
        model.train()
        x, y = data.sample(rng, cfg.batch, cfg.points)
        logits = model(torch.from_numpy(x))
        loss = torch.nn.functional.cross_entropy(logits, torch.from_numpy(y))
        if not torch.isfinite(loss):
            raise RuntimeError(f"non-finite loss at step {step}")
        opt.zero_grad()
        loss.backward()
        opt.step()
        step += 1
        if step % 50 == 0:
            history.append({"step": step, "loss": float(loss.detach()), "s": round(elapsed, 1)})
            print(f"step {step} loss {float(loss):.4f} lr {lr:.2e} {elapsed:.0f}s", flush=True)
        now = time.monotonic()
        if now - last_eval >= cfg.eval_every_s or now - start >= budget:
            last_eval = now
            recalibrate_batchnorm(model, data, cfg)
            metrics = evaluate_cache(model, val_paths)
            print({k: round(v, 5) for k, v in metrics.items()}, flush=True)
            if metrics["pointnet_accuracy"] > best["pointnet_accuracy"]:
                best = {**metrics, "step": step}
                save_weights(model, str(out_dir / "bead.pt"))
    # The cosine schedule ends at a small rate: the final model is kept unless an earlier
    # check was clearly better.
    recalibrate_batchnorm(model, data, cfg)
    metrics = evaluate_cache(model, val_paths)
    if metrics["pointnet_accuracy"] >= best["pointnet_accuracy"] - 1e-3:
        best = {**metrics, "step": step}
        save_weights(model, str(out_dir / "bead.pt"))
    best["steps_total"] = step
    best["train_seconds"] = round(time.monotonic() - start, 1)
    best["history"] = history
    return best
