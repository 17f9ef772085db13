"""Train the seam segmenter (detector + refiner) within a time budget; resumable.

    seampath train --data DATA --val VAL --out runs/seam --minutes 40
    seampath train --init models/weights/seam.pt --data NEW_PROFILE --out runs/ft --minutes 15
    torchrun --nproc-per-node 4 -m app.cli train ...        # DDP, one process per GPU

Two networks share the budget, trained in interleaved steps: the Mask R-CNN detector
(``1 - refiner_fraction`` of the time) on images scaled to ``detector_max_side``, and the
refiner on orientation-normalised full-resolution crops. Learning rates follow warm-up + cosine over the *time* spent in a stage,
so a run on a busy CPU still ends annealed when its minutes are up.

RUN_DIR gets ``checkpoint.pt`` (every ``checkpoint_minutes`` and at the end, written atomically:
a kill never leaves a broken file in place of the last good one), ``log.csv``,
``loss_curve.png``, ``model.pt`` (shippable weights), ``metrics.json`` (validation).
"""

from __future__ import annotations

import csv
import math
import os
import random
import time
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path
from typing import Any, Literal

import cv2
import numpy as np
import torch
from pydantic import Field, field_validator, model_validator

from app.config import Config
from app.errors import InputError
from app.io_utils import read_image, write_json
from models.seam.augment import (
    AugmentConfig,
    boxes_from_masks,
    jpeg,
    photometric,
    random_affine,
    restyle_seams,
    warp,
)
from models.seam.build import build_segmenter, set_backbone_trainable, train_mode
from models.seam.checkpoint import (
    FORMAT,
    half_state,
    load_checkpoint,
    load_state_checked,
    save_checkpoint,
)
from models.seam.data import SeamDataset, load_dataset, load_datasets
from models.seam.infer import INFERENCE_DEFAULTS, SeamSegmenter, detector_input, resolve_device
from models.seam.refine import (
    TRAIN_SCALE_RANGE,
    Axis,
    RefinerConfig,
    RefinerNet,
    axis_from_mask,
    axis_from_points,
    box_axes,
    line_axes,
    refiner_loss,
    training_crop,
)


class NonFiniteLossError(RuntimeError):
    """The loss became NaN/inf; training stopped and the last good checkpoint was kept."""


class TrainConfig(Config):
    """Training recipe (configs/train_seam.yaml). Defaults are the CPU recipe."""

    architecture: str = "mobilenet_v3_fpn_cpu"
    seed: int = 0
    batch_size: int = 4
    det_lr: float = 0.02  # SGD; measured to converge from scratch on this CPU (MEASURED.md)
    momentum: float = 0.9
    weight_decay: float = 1e-4
    warmup_steps: int = 100
    grad_clip: float = 10.0
    refiner_fraction: float = Field(0.4, ge=0.0, le=1.0)
    refiner_lr: float = 3e-3  # AdamW
    refiner_batch: int = 8
    crops_per_image: int = 3
    # share of refiner crops along the image's own straight edges (hard negatives: weld lines,
    # knife traces, grooves, wall edges) rather than along its seams
    refiner_line_p: float = Field(0.3, ge=0.0, le=1.0)
    # every this many minutes of detector training (and at the start when fine-tuning), run the
    # detector over the training images and add its detections' axes to those lines: the
    # refiner learns to reject exactly the false seams the detector proposes; 0 = never
    mine_minutes: float = Field(15.0, ge=0.0)
    # the refiner's crops are sampled at along_step x s image px per column (and s px per row),
    # s log-uniform in this range: it covers the rough mask's scale error and inference's zoomed
    # views (first_pass_scale 0.8, refine_scales 0.8-0.58). Stages 1-5 of the
    # shipped model were trained at 0.75-1.35 (their configs say so), stage 6 at this default
    refiner_scale_range: tuple[float, float] = TRAIN_SCALE_RANGE
    # the refiner's loss (refine.refiner_loss): Dice over the batch or per crop, its weight,
    # and extra BCE weight at the seam's edges. Stages 1-10: "batch", 0.5, 0
    refiner_dice: Literal["batch", "crop"] = "batch"
    refiner_dice_weight: float = Field(0.5, ge=0.0)
    refiner_edge_weight: float = Field(0.0, ge=0.0)
    # online hard-example weighting of the refiner's crops (refine.refiner_loss); 0 = off
    refiner_hard_weight: float = Field(0.0, ge=0.0)
    init_lr_scale: float = 0.3  # learning rates × this when fine-tuning from --init
    # False: only the detector comes from --init; the refiner starts afresh, shaped by this
    # config's ``refiner`` alone (e.g. a wider one than the file's, where a GPU can train it)
    refiner_from_init: bool = True
    # processes that draw the refiner's crops ahead of its steps (``CropWorkers``); 0 = drawn in
    # the training process between steps. Why: drawing a batch (restyle, JPEG, warp, photometric)
    # is CPU work a GPU step waits for; on a 2-core CPU it would only take the net's cores
    refiner_workers: int = Field(0, ge=0, le=64)
    # the detector's backbone (and its BatchNorm statistics) kept as they are; None = only when
    # fine-tuning from --init: on 40 images of a set the model already knew, 15 minutes of
    # training everything lost 2 of 49 seams (AP50 1.000 -> 0.950), frozen it kept them all
    freeze_backbone: bool | None = None
    checkpoint_minutes: float = 3.0
    max_steps: int | None = None  # per stage; for tests and smoke runs
    val_max_images: int = 200
    detector: dict[str, Any] = Field(default_factory=dict)
    refiner: dict[str, Any] = Field(default_factory=dict)
    inference: dict[str, Any] = Field(default_factory=dict)
    augment: dict[str, Any] = Field(default_factory=dict)

    @field_validator("refiner_scale_range")
    @classmethod
    def _scale_range(cls, v: tuple[float, float]) -> tuple[float, float]:
        if not 0.25 <= v[0] <= v[1] <= 4.0:
            raise ValueError("expected [low, high] with 0.25 <= low <= high <= 4")
        return v

    @model_validator(mode="after")
    def _hard_weight_per_crop(self) -> TrainConfig:
        if self.refiner_hard_weight > 0 and self.refiner_dice != "crop":
            raise ValueError("refiner_hard_weight > 0 needs refiner_dice: crop (a loss per crop)")
        return self


# ----------------------------------------------------------------------------- data


class ImageCache:
    """Decoded images and instance masks, read once (a few hundred 640x480 images fit in RAM)."""

    def __init__(self, dataset: SeamDataset) -> None:
        self.images: list[np.ndarray] = []
        self.masks: list[np.ndarray] = []
        self.lines: list[list[Axis]] = []  # the image's straight edges (hard negatives)
        self.mined: list[list[Axis]] = []  # axes of the detector's own detections
        self.seam_lines: list[list[Axis]] = []  # where the seam runs or ran (if the data says)
        for s in dataset.samples:
            img = read_image(s.path)
            if img.shape[:2] != (s.height, s.width):
                raise InputError(
                    f"{s.path}: expected {s.width}x{s.height} (annotation), got {img.shape[1]}x{img.shape[0]}"
                )
            self.images.append(img)
            self.masks.append(s.masks())
            self.lines.append(line_axes(img))
            self.mined.append([])
            known = axis_from_points(np.asarray(s.seam_line)) if s.seam_line else None
            self.seam_lines.append([known] if known is not None else [])

    def axes(self, i: int) -> list[Axis]:
        return self.lines[i] + self.mined[i]

    def hints(self, i: int) -> list[Axis]:
        """Where a false seam is likeliest on a seamless image: the seam line (when known)
        weighted like all the detector's detections together, and those detections."""
        known = self.seam_lines[i] * max(1, len(self.mined[i]))
        return known + self.mined[i]

    def __len__(self) -> int:
        return len(self.images)


def detector_sample(
    image: np.ndarray,
    masks: np.ndarray,
    rng: np.random.Generator,
    aug: AugmentConfig,
    max_side: int,
) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    """Augment at full resolution, then scale to the detector's input as inference does."""
    h, w = image.shape[:2]
    image, masks = restyle_seams(image, masks, rng, aug)
    img, mks = warp(image, masks, random_affine(w, h, rng, aug))
    small, _ = detector_input(jpeg(img, rng, aug), max_side)
    # photometric() works on BGR; detector_input returned RGB
    small = np.ascontiguousarray(
        photometric(small[..., ::-1], rng, aug, with_jpeg=False)[..., ::-1]
    )
    sh, sw = small.shape[:2]
    if len(mks):
        mks = np.stack(
            [
                cv2.resize(m.astype(np.float32), (sw, sh), interpolation=cv2.INTER_AREA) > 0.5
                for m in mks
            ]
        ).astype(np.uint8)
    boxes, keep = (
        boxes_from_masks(mks, min_pixels=4) if len(mks) else (np.zeros((0, 4), np.float32), [])
    )
    mks = mks[keep] if len(keep) else np.zeros((0, sh, sw), np.uint8)
    x = torch.from_numpy(small).permute(2, 0, 1).float() / 255.0
    target = {
        "boxes": torch.from_numpy(boxes).float().reshape(-1, 4),
        "labels": torch.ones(len(boxes), dtype=torch.int64),
        "masks": torch.from_numpy(mks),
    }
    return x, target


def refiner_crops(
    cache: ImageCache,
    n: int,
    per_image: int,
    rng: np.random.Generator,
    aug: AugmentConfig,
    cfg: RefinerConfig,
    line_p: float,
    scale_range: tuple[float, float],
) -> tuple[np.ndarray, np.ndarray]:
    """``n`` refiner training crops: uint8 [n, H, L, 3] BGR and float32 [n, H, L] targets."""
    crops, targets = [], []
    while len(crops) < n:
        i = int(rng.integers(len(cache)))
        img, masks = restyle_seams(cache.images[i], cache.masks[i], rng, aug)
        img = jpeg(img, rng, aug)
        for _ in range(per_image):
            c, t = training_crop(
                img, masks, rng, cfg, cache.axes(i), line_p, cache.hints(i), scale_range
            )
            crops.append(photometric(c, rng, aug, with_jpeg=False))
            targets.append(t)
    return np.stack(crops[:n]), np.stack(targets[:n]).astype(np.float32)


def crops_to_tensors(crops: np.ndarray, targets: np.ndarray) -> tuple[torch.Tensor, torch.Tensor]:
    x = torch.from_numpy(crops).permute(0, 3, 1, 2).float()
    y = torch.from_numpy(targets)[:, None].float()
    return x, y


def _crop_worker(
    draw: Callable[[np.random.Generator], tuple[np.ndarray, np.ndarray]],
    seed: list[int],
    queue: Any,
) -> None:
    rng = np.random.default_rng(seed)
    try:
        while True:
            queue.put(draw(rng))
    except Exception as exc:  # the training process raises it (a worker's traceback is lost)
        queue.put(f"refiner crop worker {seed[-1]}: {type(exc).__name__}: {exc}")


class CropWorkers:
    """Processes that draw refiner batches ahead of the training loop (``refiner_workers``).

    Forked, so each shares the training images (``ImageCache``) copy-on-write instead of
    receiving a pickled copy; each draws from its own generator, seeded from ``seed`` and its
    index, so a run stays seeded, but which worker's batch comes next depends on their timing.
    A worker's error is raised by ``get`` with its message. ``close`` ends them (they are
    daemons too: a training process that dies takes them with it)."""

    def __init__(
        self,
        draw: Callable[[np.random.Generator], tuple[np.ndarray, np.ndarray]],
        workers: int,
        seed: list[int],
        depth: int = 3,
    ) -> None:
        import multiprocessing as mp

        ctx = mp.get_context("fork")
        self.queue = ctx.Queue(maxsize=max(2, depth * workers))
        self.procs = [
            ctx.Process(target=_crop_worker, args=(draw, [*seed, k], self.queue), daemon=True)
            for k in range(workers)
        ]
        # one OpenCV thread each (workers side by side fill the cores), set before the fork:
        # cv2.setNumThreads (like torch.set_num_threads) called in a forked child waits on the
        # parent's thread pool forever
        threads = cv2.getNumThreads()
        cv2.setNumThreads(1)
        try:
            for proc in self.procs:
                proc.start()
        finally:
            cv2.setNumThreads(threads)

    def get(self, timeout_s: float = 300.0) -> tuple[np.ndarray, np.ndarray]:
        import queue

        try:
            item = self.queue.get(timeout=timeout_s)
        except queue.Empty:
            alive = sum(p.is_alive() for p in self.procs)
            raise RuntimeError(
                f"refiner crop workers: no batch in {timeout_s:.0f} s ({alive} of "
                f"{len(self.procs)} alive)"
            ) from None
        if isinstance(item, str):
            self.close()
            raise RuntimeError(item)
        return item

    def close(self) -> None:
        for proc in self.procs:
            if proc.is_alive():
                proc.terminate()
        for proc in self.procs:
            proc.join(timeout=10)
        self.queue.close()
        self.procs = []


# ----------------------------------------------------------------------------- schedule


def lr_factor(step: int, progress: float, warmup: int) -> float:
    """Linear warm-up over ``warmup`` steps, then cosine decay over the stage's time to 2 %."""
    warm = min(1.0, (step + 1) / max(1, warmup))
    cos = 0.02 + 0.98 * 0.5 * (1 + math.cos(math.pi * min(1.0, progress)))
    return warm * cos


def seed_everything(seed: int) -> None:
    random.seed(seed)
    np.random.seed(seed % (2**32))
    torch.manual_seed(seed)


# ----------------------------------------------------------------------------- the run


class Trainer:
    def __init__(
        self,
        cfg: TrainConfig,
        data: SeamDataset,
        out: Path,
        *,
        val: SeamDataset | None = None,
        minutes: float = 30.0,
        device: str = "auto",
        init: str | None = None,
        resume: bool = False,
        command: str = "",
        progress: bool = True,
    ) -> None:
        self.cfg, self.data, self.val, self.out = cfg, data, val, out
        self.budget_s = minutes * 60.0
        self.progress = progress
        self.command = command
        self.rank, self.world = _dist_setup()
        self.device = resolve_device(device)
        if self.device.type == "cuda" and self.world > 1:
            self.device = torch.device("cuda", int(os.environ.get("LOCAL_RANK", 0)))
            torch.cuda.set_device(self.device)
        if self.device.type == "cuda" and not torch.cuda.is_available():
            raise InputError("--device: cuda requested but no CUDA device is available")
        self.amp = self.device.type == "cuda"
        if len(data) == 0:
            raise InputError(f"{data.root}: expected at least one image, got none")
        self.aug = AugmentConfig(**cfg.augment)
        self.state: dict[str, Any] = {
            "step": {"detector": 0, "refiner": 0},
            "elapsed": {"detector": 0.0, "refiner": 0.0},
        }
        model_cfg = {
            "detector": dict(cfg.detector),
            "refiner": dict(cfg.refiner),
            "inference": {**INFERENCE_DEFAULTS, **cfg.inference},
        }
        self.architecture = cfg.architecture
        init_ckpt = None
        ckpt_path = out / "checkpoint.pt"
        if resume and ckpt_path.is_file():
            init_ckpt = None
            resume_ckpt = load_checkpoint(ckpt_path)
            model_cfg = resume_ckpt["config"]
            self.architecture = resume_ckpt["architecture"]
        else:
            resume_ckpt = None
            if init is not None:
                init_ckpt = load_checkpoint(init, architecture=None)
                if init_ckpt.get("architecture") not in (None, cfg.architecture):
                    raise InputError(
                        f"{init}: architecture: expected {cfg.architecture!r} (the config), "
                        f"got {init_ckpt['architecture']!r}"
                    )
                if init_ckpt.get("config"):  # the architecture's shape comes from the file
                    model_cfg["detector"] = init_ckpt["config"].get("detector", {})
                    # the config may grow the refiner (strip_context, full_res_block) where
                    # the file is silent
                    if cfg.refiner_from_init:
                        model_cfg["refiner"] = {
                            **model_cfg["refiner"],
                            **init_ckpt["config"].get("refiner", {}),
                        }
                    model_cfg["inference"] = {
                        **model_cfg["inference"],
                        **init_ckpt["config"].get("inference", {}),
                    }
        self.model_cfg = model_cfg
        seed_everything(cfg.seed + self.rank)
        self.rng = np.random.default_rng(cfg.seed + 1000 * self.rank)
        self.detector = build_segmenter(architecture=self.architecture, **model_cfg["detector"])
        self.refiner_cfg = RefinerConfig(**model_cfg["refiner"])
        self.refiner = RefinerNet.from_config(self.refiner_cfg)
        lr_scale = 1.0
        if init_ckpt is not None:
            load_state_checked(self.detector, init_ckpt["model"], init, "model")
            if init_ckpt.get("refiner") and cfg.refiner_from_init:
                file_refiner = (init_ckpt.get("config") or {}).get("refiner", {})
                grown = RefinerNet.grown_parts(self.refiner_cfg, file_refiner)
                load_state_checked(
                    self.refiner,
                    init_ckpt["refiner"],
                    init,
                    "refiner",
                    may_lack=grown,
                )
            lr_scale = cfg.init_lr_scale
        self.lr_scale = lr_scale
        self.init = init
        frozen = cfg.freeze_backbone
        if frozen is None:  # a resumed run keeps what it started with
            started = (resume_ckpt or {}).get("train") or {}
            frozen = bool(started.get("backbone_frozen", init_ckpt is not None))
        self.backbone_frozen = frozen
        if frozen:
            set_backbone_trainable(self.detector, False)
        self.detector.to(self.device)
        self.refiner.to(self.device)
        self.det_params = [p for p in self.detector.parameters() if p.requires_grad]
        self.det_opt = torch.optim.SGD(
            self.det_params,
            lr=cfg.det_lr * lr_scale,
            momentum=cfg.momentum,
            weight_decay=cfg.weight_decay,
        )
        self.ref_opt = torch.optim.AdamW(
            self.refiner.parameters(), lr=cfg.refiner_lr * lr_scale, weight_decay=1e-4
        )
        self.scaler = torch.amp.GradScaler("cuda", enabled=self.amp)
        self.ref_scaler = torch.amp.GradScaler("cuda", enabled=self.amp)
        if resume_ckpt is not None:
            self._restore(resume_ckpt, ckpt_path)
        self.det_module: torch.nn.Module = self.detector
        self.ref_module: torch.nn.Module = self.refiner
        if self.world > 1:
            from torch.nn.parallel import DistributedDataParallel

            ids = [self.device.index] if self.device.type == "cuda" else None
            self.det_module = DistributedDataParallel(
                self.detector, device_ids=ids, find_unused_parameters=True
            )
            self.ref_module = DistributedDataParallel(self.refiner, device_ids=ids)
        self.cache = ImageCache(data)
        self.workers: CropWorkers | None = None
        self.worker_starts = 0
        self.last_ckpt = time.monotonic()

    # -- checkpoints -----------------------------------------------------------------------

    def _payload(self, *, shipping: bool) -> dict[str, Any]:
        det = self.detector.state_dict()
        ref = self.refiner.state_dict()
        payload: dict[str, Any] = {
            "format": FORMAT,
            "architecture": self.architecture,
            "config": self.model_cfg,
            "model": half_state(det) if shipping else det,
            "refiner": half_state(ref) if shipping else ref,
        }
        if not shipping:
            payload["train"] = {
                "det_opt": self.det_opt.state_dict(),
                "ref_opt": self.ref_opt.state_dict(),
                "scaler": self.scaler.state_dict(),
                "ref_scaler": self.ref_scaler.state_dict(),
                "step": dict(self.state["step"]),
                "elapsed": dict(self.state["elapsed"]),
                "torch_rng": torch.get_rng_state(),
                "np_rng": self.rng.bit_generator.state,
                "lr_scale": self.lr_scale,
                "backbone_frozen": self.backbone_frozen,
            }
        return payload

    def save(self) -> None:
        if self.rank == 0:
            save_checkpoint(self.out / "checkpoint.pt", self._payload(shipping=False))
        self.last_ckpt = time.monotonic()

    def _restore(self, ckpt: dict[str, Any], path: Path) -> None:
        load_state_checked(self.detector, ckpt["model"], path, "model")
        load_state_checked(self.refiner, ckpt["refiner"], path, "refiner")
        tr = ckpt.get("train")
        if not tr:
            raise InputError(
                f"{path}: expected a training checkpoint with optimizer state for --resume"
            )
        self.det_opt.load_state_dict(tr["det_opt"])
        self.ref_opt.load_state_dict(tr["ref_opt"])
        self.scaler.load_state_dict(tr["scaler"])
        self.ref_scaler.load_state_dict(tr["ref_scaler"])
        self.state = {
            "step": dict(tr["step"]),
            "elapsed": dict(tr["elapsed"]),
        }
        torch.set_rng_state(tr["torch_rng"])
        self.rng.bit_generator.state = tr["np_rng"]
        self.lr_scale = float(tr.get("lr_scale", 1.0))

    # -- logging ---------------------------------------------------------------------------

    def _log(self, row: dict[str, Any]) -> None:
        if self.rank != 0:
            return
        path = self.out / "log.csv"
        fields = [
            "stage",
            "step",
            "elapsed_s",
            "lr",
            "loss",
            "loss_classifier",
            "loss_box_reg",
            "loss_mask",
            "loss_objectness",
            "loss_rpn_box_reg",
        ]
        new = not path.is_file()
        with open(path, "a", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=fields, extrasaction="ignore")
            if new:
                w.writeheader()
            w.writerow(row)

    # -- stages ----------------------------------------------------------------------------

    def _stage_budget(self, stage: str) -> float:
        f = self.cfg.refiner_fraction
        return self.budget_s * (f if stage == "refiner" else 1.0 - f)

    def _stop_flag(self, stop: bool) -> bool:
        if self.world == 1:
            return stop
        import torch.distributed as dist

        t = torch.tensor([1.0 if stop else 0.0], device=self.device)
        dist.all_reduce(t, op=dist.ReduceOp.MAX)
        return bool(t.item() > 0)

    def _pick_stage(self) -> str | None:
        """The stage that is furthest behind its share of the budget, or None when both are done.

        Interleaving (rather than detector first, refiner second) means every checkpoint holds
        two partly trained networks: a run cut short on a busy machine still ships both.
        """
        cfg = self.cfg
        best, best_progress = None, 2.0
        for stage in ("detector", "refiner"):
            budget = self._stage_budget(stage)
            if budget <= 0:
                continue
            progress = self.state["elapsed"][stage] / budget
            capped = cfg.max_steps is not None and self.state["step"][stage] >= cfg.max_steps
            if progress < 1.0 and not capped and progress < best_progress:
                best, best_progress = stage, progress
        return best

    def _run_interleaved(self) -> None:
        cfg = self.cfg
        warmup = cfg.warmup_steps if self.init is None else max(1, cfg.warmup_steps // 5)
        bar = None
        if self.progress and self.rank == 0:
            from tqdm import tqdm

            done = sum(self.state["elapsed"].values())
            bar = tqdm(
                total=round(self.budget_s),
                desc="train",
                initial=min(round(self.budget_s), round(done)),
                bar_format="{l_bar}{bar}| {n:.0f}/{total:.0f} s [{elapsed}<{remaining}{postfix}]",
            )
        max_side = int(self.model_cfg["inference"]["detector_max_side"])
        # mining needs a detector that finds something: at once when fine-tuning or resuming,
        # otherwise after the first ``mine_minutes`` of detector training
        period = cfg.mine_minutes * 60
        trained = self.init is not None or self.state["step"]["detector"] > 0
        next_mine = self.state["elapsed"]["detector"] if trained else period
        while True:
            mine = period > 0 and cfg.refiner_line_p > 0
            if mine and self.state["elapsed"]["detector"] >= next_mine:
                self._stop_workers()  # they hold the cache as it was before these axes
                self._mine_detections()
                next_mine = self.state["elapsed"]["detector"] + period
            stage = self._pick_stage()
            if self._stop_flag(stage is None):
                break
            # ranks agree on the stage: their clocks differ, so rank 0's choice is broadcast
            stage = self._agree(stage or "detector")
            budget = self._stage_budget(stage)
            opt = self.det_opt if stage == "detector" else self.ref_opt
            base_lr = (cfg.det_lr if stage == "detector" else cfg.refiner_lr) * self.lr_scale
            step = self.state["step"][stage]
            progress = self.state["elapsed"][stage] / budget
            t0 = time.monotonic()
            lr = base_lr * lr_factor(step, progress, warmup)
            for g in opt.param_groups:
                g["lr"] = lr
            losses = self._detector_step(max_side) if stage == "detector" else self._refiner_step()
            total = float(sum(losses.values()))
            if not math.isfinite(total):
                detail = {k: round(v, 4) for k, v in losses.items()}
                raise NonFiniteLossError(
                    f"{stage} step {step}: loss is {total} ({detail}); "
                    f"stopped, last good checkpoint kept in {self.out / 'checkpoint.pt'}"
                )
            dt = time.monotonic() - t0
            self.state["elapsed"][stage] += dt
            self.state["step"][stage] = step + 1
            self._log(
                {
                    "stage": stage,
                    "step": step,
                    "elapsed_s": round(self.state["elapsed"][stage], 2),
                    "lr": f"{lr:.6g}",
                    "loss": f"{total:.5f}",
                    **{k: f"{v:.5f}" for k, v in losses.items()},
                }
            )
            if bar is not None:
                bar.update(min(dt, max(0.0, self.budget_s - bar.n)))
                bar.set_postfix(stage=stage[:3], step=step, loss=f"{total:.3f}")
            if time.monotonic() - self.last_ckpt > cfg.checkpoint_minutes * 60:
                self.save()
        if bar is not None:
            bar.close()

    def _agree(self, stage: str) -> str:
        if self.world == 1:
            return stage
        import torch.distributed as dist

        t = torch.tensor([0.0 if stage == "detector" else 1.0], device=self.device)
        dist.broadcast(t, src=0)
        return "detector" if t.item() == 0.0 else "refiner"

    def _detector_step(self, max_side: int) -> dict[str, float]:
        train_mode(self.detector, backbone_frozen=self.backbone_frozen)
        images, targets = [], []
        for _ in range(self.cfg.batch_size):
            i = int(self.rng.integers(len(self.cache)))
            x, t = detector_sample(
                self.cache.images[i], self.cache.masks[i], self.rng, self.aug, max_side
            )
            images.append(x.to(self.device))
            targets.append({k: v.to(self.device) for k, v in t.items()})
        with torch.autocast(self.device.type, enabled=self.amp):
            loss_dict = self.det_module(images, targets)
            loss = sum(loss_dict.values())
        if not torch.isfinite(loss):
            return {k: float(v) for k, v in loss_dict.items()}
        self.det_opt.zero_grad(set_to_none=True)
        self.scaler.scale(loss).backward()
        self.scaler.unscale_(self.det_opt)
        torch.nn.utils.clip_grad_norm_(self.det_params, self.cfg.grad_clip)
        self.scaler.step(self.det_opt)
        self.scaler.update()
        return {k: float(v.detach()) for k, v in loss_dict.items()}

    @torch.no_grad()
    def _mine_detections(self) -> None:
        """Axes of the detector's detections on every training image (true and false alike;
        the crop's target comes from the true masks), plus their boxes' diagonals, which
        inference tries too. Not counted in either stage's time budget."""
        seg = SeamSegmenter(
            self.detector, None, self.refiner_cfg, self.model_cfg["inference"], self.device
        )
        found = 0
        for i, img in enumerate(self.cache.images):
            axes: list[Axis] = []
            for mask, _score, box in seg.rough(img):
                a = axis_from_mask(mask)
                axes.extend(([a] if a is not None else []) + box_axes(box))
            self.cache.mined[i] = axes
            found += len(axes)
        if self.progress and self.rank == 0:
            print(f"[train] mined {found} detection axes on {len(self.cache)} images", flush=True)

    def _draw_refiner_crops(self, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        cfg = self.cfg
        return refiner_crops(
            self.cache,
            cfg.refiner_batch,
            cfg.crops_per_image,
            rng,
            self.aug,
            self.refiner_cfg,
            cfg.refiner_line_p,
            cfg.refiner_scale_range,
        )

    def _stop_workers(self) -> None:
        if self.workers is not None:
            self.workers.close()
            self.workers = None

    def _refiner_step(self) -> dict[str, float]:
        self.refiner.train()
        if self.cfg.refiner_workers > 0:
            if self.workers is None:  # (re)started after each mining: they copy the cache
                self.worker_starts += 1
                seed = [self.cfg.seed, self.rank, self.worker_starts]
                self.workers = CropWorkers(self._draw_refiner_crops, self.cfg.refiner_workers, seed)
            x, y = crops_to_tensors(*self.workers.get())
        else:
            x, y = crops_to_tensors(*self._draw_refiner_crops(self.rng))
        x, y = x.to(self.device), y.to(self.device)
        with torch.autocast(self.device.type, enabled=self.amp):
            logits = self.ref_module(x)
        loss = refiner_loss(
            logits.float(),
            y,
            dice=self.cfg.refiner_dice,
            edge_weight=self.cfg.refiner_edge_weight,
            dice_weight=self.cfg.refiner_dice_weight,
            hard_weight=self.cfg.refiner_hard_weight,
        )
        if not torch.isfinite(loss):
            return {"loss_refiner": float(loss)}
        self.ref_opt.zero_grad(set_to_none=True)
        self.ref_scaler.scale(loss).backward()
        self.ref_scaler.unscale_(self.ref_opt)
        torch.nn.utils.clip_grad_norm_(self.refiner.parameters(), self.cfg.grad_clip)
        self.ref_scaler.step(self.ref_opt)
        self.ref_scaler.update()
        return {"loss_refiner": float(loss.detach())}

    # -- top level -------------------------------------------------------------------------

    def run(self) -> dict[str, Any]:
        self.out.mkdir(parents=True, exist_ok=True)
        try:
            self._run_interleaved()
        finally:
            self._stop_workers()
        self.save()
        result: dict[str, Any] = {}
        if self.rank == 0:
            save_checkpoint(self.out / "model.pt", self._payload(shipping=True))
            self._add_int8_refiner()
            plot_losses(self.out / "log.csv", self.out / "loss_curve.png")
            result = self.validate()
        _dist_barrier(self.world)
        return result

    def _add_int8_refiner(self, n: int = 96) -> None:
        """model.pt gets an int8 refiner for ONNX Runtime, calibrated on crops of this run's
        training images (drawn as training draws them); skipped without onnxruntime."""
        try:
            import onnxruntime  # noqa: F401
        except ImportError:
            return
        from models.seam.export import add_int8_refiner

        crops, _ = refiner_crops(
            self.cache,
            n,
            self.cfg.crops_per_image,
            np.random.default_rng(self.cfg.seed),
            self.aug,
            self.refiner_cfg,
            self.cfg.refiner_line_p,
            self.cfg.refiner_scale_range,
        )
        add_int8_refiner(self.out / "model.pt", crops)

    def validate(self) -> dict[str, Any]:
        from models.seam.evaluate import evaluate_segmenter

        seg = SeamSegmenter(
            self.detector, self.refiner, self.refiner_cfg, self.model_cfg["inference"], self.device
        )
        val, split = (
            (self.val, "val") if self.val is not None else (self.data, "train (no --val given)")
        )
        subset = SeamDataset(val.root, val.format, val.samples[: self.cfg.val_max_images])
        metrics = evaluate_segmenter(seg, subset, out_dir=None)
        metrics = {
            "split": split,
            "data": str(subset.root),
            **metrics,
            "train": {
                "command": self.command,
                "architecture": self.architecture,
                "seed": self.cfg.seed,
                "minutes": self.budget_s / 60.0,
                "device": str(self.device),
                "world_size": self.world,
                "steps": dict(self.state["step"]),
                "elapsed_s": {k: round(v, 1) for k, v in self.state["elapsed"].items()},
                "init": self.init,
                "backbone_frozen": self.backbone_frozen,
                "images": len(self.data),
                "augment": asdict(self.aug),
            },
        }
        write_json(self.out / "metrics.json", metrics)
        return metrics


def plot_losses(csv_path: Path, png_path: Path) -> None:
    """Loss curves of both stages (smoothed) from log.csv."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from app.io_utils import atomic_write

    if not csv_path.is_file():
        return
    with open(csv_path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for ax, stage in zip(axes, ("detector", "refiner"), strict=True):
        ys = np.array([float(r["loss"]) for r in rows if r["stage"] == stage])
        if len(ys):
            k = max(1, len(ys) // 50)
            smooth = np.convolve(ys, np.ones(k) / k, mode="valid")
            ax.plot(ys, alpha=0.3)
            ax.plot(np.arange(len(smooth)) + k // 2, smooth)
        ax.set_title(f"{stage} loss")
        ax.set_xlabel("step")
        ax.set_yscale("log")
    fig.tight_layout()
    atomic_write(png_path, lambda tmp: fig.savefig(tmp, dpi=80))
    plt.close(fig)


def _dist_setup() -> tuple[int, int]:
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world <= 1:
        return 0, 1
    import torch.distributed as dist

    if not dist.is_initialized():
        dist.init_process_group("nccl" if torch.cuda.is_available() else "gloo")
    return dist.get_rank(), dist.get_world_size()


def _dist_barrier(world: int) -> None:
    if world > 1:
        import torch.distributed as dist

        dist.barrier()


def train(
    data: str | Path | list[str | Path],
    out: str | Path,
    *,
    val: str | Path | None = None,
    config: TrainConfig | None = None,
    minutes: float = 30.0,
    device: str = "auto",
    init: str | None = None,
    resume: bool = False,
    command: str = "",
    progress: bool = True,
) -> dict[str, Any]:
    """Train (on one data set or several together) and validate; returns the metrics written to
    ``out/metrics.json``."""
    cfg = config or TrainConfig()
    trainer = Trainer(
        cfg,
        load_datasets(list(data) if isinstance(data, list) else [data]),
        Path(out),
        val=load_dataset(val) if val is not None else None,
        minutes=minutes,
        device=device,
        init=init,
        resume=resume,
        command=command,
        progress=progress,
    )
    return trainer.run()
