"""Seam inference for the cleaning cycle: detector (rough) → refiner (full-resolution) masks.

    seg = SeamSegmenter.load()                 # models/weights/seam.pt
    for det in seg.predict(image_bgr):         # uint8[H, W, 3] BGR, as cv2 reads it
        det.mask, det.score, det.box           # bool[H, W], float, (x1, y1, x2, y2) px

``predict`` returns every detection down to ``min_score`` (for COCO AP), scored by the refiner
(``refined_score``) when refinement is on; the cycle should act
only on those with ``score >= seg.score_threshold`` (the operating point in the manifest).
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import torch
from torch import nn

from app.errors import InputError
from models.seam.build import build_segmenter
from models.seam.checkpoint import load_checkpoint, load_state_checked
from models.seam.refine import (
    Axis,
    RefinerConfig,
    RefinerNet,
    box_axes,
    elongation,
    frame_for_axis,
    mask_pixels,
    refine_mask,
    run_frame,
)

DEFAULT_WEIGHTS = Path(__file__).resolve().parents[1] / "weights" / "seam.pt"

# Inference settings stored in the checkpoint's config["inference"]; these are the defaults.
INFERENCE_DEFAULTS: dict[str, Any] = {
    "detector_max_side": 256,
    "min_score": 0.05,
    "score_threshold": 0.8,  # on the refined score; chosen on validation
    "max_refine": 1,  # refine the best rough detection only: same AP on the tuning set, -45 % time
    # when none of those refined reaches score_threshold, refine the next rough detections, one
    # at a time, until one does or this many were tried. Why: the detector's best box sometimes
    # lies off the seam (a false line, a stretch of the wrong edge) while its next one holds
    # it; refining the first finds nothing and the seam is lost. Measured with the stage-9
    # model (the manifest's inference_updates): the fine-tune gate's model AP50 0.940 -> 0.970,
    # tuning 404 AP50 0.980 -> 1.000; 2 fallbacks found no more than 1 on seven sets
    "fallback_refine": 1,
    "refine": True,
    "refine_passes": 2,
    "full_line_passes": True,  # later passes' crops span the whole axis line, not mask + margin
    # The last pass looks at its crop zoomed in (along_step and across_step times each scale)
    # and averages the maps: finer edges across the strip. With the stage-5 refiner (trained at
    # scales 0.75-1.35), mean AP90 / AP75 over six sets (ours: test 303, tuning 404, validation
    # 202, the bench's 77001; the alt renderer's 31 and 41):
    #   scale 1 mirrored (refine_flips 2, the default before)      0.688 / 0.955
    #   scales 1 and 0.7, not mirrored (same time)                  0.730 / 0.960
    #   scales 1 and 0.7, each mirrored (+24-31 ms an image)        0.739 / 0.961
    # Stage 6 trained the refiner at 0.55-1.1 (configs/train_seam_refiner_zoom.yaml); with it,
    # mean AP90 / AP75 over those six sets and a fresh one (seed 9090, 200 images):
    #   scales 1 and 0.7     0.779 / 0.958      scales 0.8 and 0.6     0.806 / 0.967
    #   scales 0.8 and 0.65  0.811 / 0.969      scales 0.7 and 0.55    0.810 / 0.967
    #   (the stage-5 refiner at 1 and 0.7 on the same seven sets: 0.736 / 0.957)
    # With the stage-12 refiner, four scales instead of two (each map's edge noise averages
    # out), AP90 with [0.8, 0.65] -> [0.8, 0.72, 0.65, 0.58]: 300 fresh images (seeds 5151,
    # 5252) 0.814 / 0.730 -> 0.836 / 0.740, mean IoU 0.933 / 0.923 -> 0.933 / 0.924; six
    # scales 0.85-0.6 0.824 / 0.749, four mirrored (refine_flips 2) 0.821 / 0.749; ~+25 ms
    # refine_flips: 1 = off, 2 = the crop mirrored across the seam too, 3 = and along it
    "refine_flips": 1,
    "refine_scales": [0.8, 0.72, 0.65, 0.58],
    # the first pass (along the detector's rough axis) zoomed the same way. 0.8 instead of 1 with
    # the stage-6 refiner (trained at 0.55-1.1): the same AP on tuning 404, validation, bench,
    # alt 31 and 41; camera variants (bench_segment_camera) white-balance cast and monochrome
    # AP50 0.96 -> 0.98 (a low-contrast seam the first pass lost at 1); fresh 200 (seed 9090)
    # AP50 0.990 -> 1.000, AP75 0.949 -> 0.968, AP90 0.790 -> 0.805, 1 of 33 negatives flagged
    # (0 before); ~+10 ms an image
    "first_pass_scale": 0.8,
    # keep only the refined mask's seam: its largest blob, the blobs along its line, and blobs
    # this near those (refine.seam_pieces); None: every blob. 50 px, measured with the stage-5
    # model: test set (seed 303) AP75 0.919 -> 0.939, AP90 0.696 -> 0.733; the same on the
    # validation, tuning and alt-renderer sets; +4-12 ms an image where a mask has several blobs
    "max_gap_px": 50.0,
    # "auto": the refiner through ONNX Runtime on the CPU when it is installed (faster), else
    # torch; "torch" or "onnx" to force one
    "runtime": "auto",
    # ONNX Runtime runs the checkpoint's int8 refiner when it has one (export --int8-data);
    # False: float32 (see the manifest for what int8 costs in AP and saves in time)
    "refiner_int8": True,
    "nms_iou": 0.5,
    # try the box's diagonals / long side too when the rough mask is not a clear strip
    "axis_search": True,
    "search_below_elongation": 30.0,
    # refined score = refiner's mean probability over the mask x min(1, length / this)
    "full_length_px": 300.0,
}


def _first_scale(value: Any) -> float:
    """``inference.first_pass_scale``: one zoom factor in [0.5, 1.5]."""
    if isinstance(value, (int, float)) and not isinstance(value, bool) and 0.5 <= value <= 1.5:
        return float(value)
    raise InputError(f"inference.first_pass_scale: expected a number in [0.5, 1.5], got {value!r}")


def _fallbacks(value: Any) -> int:
    """``inference.fallback_refine``: a whole number of rough detections, 0 or more."""
    if isinstance(value, int) and not isinstance(value, bool) and value >= 0:
        return value
    raise InputError(f"inference.fallback_refine: expected a whole number >= 0, got {value!r}")


def _scales(value: Any) -> tuple[float, ...]:
    """``inference.refine_scales``: a non-empty list of zoom factors in [0.5, 1.5]."""
    try:
        scales = tuple(float(v) for v in value)
    except (TypeError, ValueError):
        scales = ()
    if not scales or not all(0.5 <= v <= 1.5 for v in scales):
        raise InputError(
            f"inference.refine_scales: expected a list of numbers in [0.5, 1.5], got {value!r}"
        )
    return scales


@dataclass
class Detection:
    mask: np.ndarray  # bool[H, W]
    score: float
    box: tuple[float, float, float, float]  # x1, y1, x2, y2 (pixel edges)


def resolve_device(device: str | torch.device) -> torch.device:
    if str(device) == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    return torch.device(device)


def mask_box(mask: np.ndarray) -> tuple[float, float, float, float]:
    ys, xs = mask_pixels(mask)
    if len(xs) == 0:
        return (0.0, 0.0, 0.0, 0.0)
    return (float(xs.min()), float(ys.min()), float(xs.max() + 1), float(ys.max() + 1))


def mask_iou(a: np.ndarray, b: np.ndarray) -> float:
    inter = np.logical_and(a, b).sum()
    union = np.logical_or(a, b).sum()
    return float(inter / union) if union else 0.0


def _mask_nms(masks: list[np.ndarray], iou: float) -> list[int]:
    """Indices kept by greedy suppression in the given (score) order."""
    keep: list[int] = []
    for i, m in enumerate(masks):
        if all(mask_iou(m, masks[j]) <= iou for j in keep):
            keep.append(i)
    return keep


def refined_score(mask: np.ndarray, mean_prob: float, full_length_px: float) -> float:
    """Confidence of a refined seam: how sure the full-resolution refiner is, times how much of
    a full seam's length it found. On validation this ranks true seams above false ones far
    better than the detector's class score (AP50 0.29 vs 0.16 for an early checkpoint), because
    the refiner sees the strip at full resolution and a stray detection leaves only a stub."""
    ys, xs = mask_pixels(mask)
    length = math.hypot(float(np.ptp(xs)), float(np.ptp(ys))) if len(xs) else 0.0
    return float(mean_prob * min(1.0, length / full_length_px))


def detector_input(image_bgr: np.ndarray, max_side: int) -> tuple[np.ndarray, float]:
    """RGB uint8 image scaled so its longer side is ``max_side`` (area-averaged) and the scale."""
    h, w = image_bgr.shape[:2]
    s = max_side / float(max(h, w))
    small = cv2.resize(image_bgr, (round(w * s), round(h * s)), interpolation=cv2.INTER_AREA)
    return cv2.cvtColor(small, cv2.COLOR_BGR2RGB), s


class SeamSegmenter:
    def __init__(
        self,
        detector: nn.Module,
        refiner: RefinerNet | None,
        refiner_cfg: RefinerConfig,
        inference: dict[str, Any] | None = None,
        device: str | torch.device = "cpu",
        threads: int | None = None,
        refiner_int8: dict[str, Any] | None = None,
    ) -> None:
        self.device = resolve_device(device)
        # ONNX Runtime's threads (None: torch's count when the sessions are built)
        self.threads = threads
        self.detector = detector.to(self.device).eval()
        self.refiner = refiner.to(self.device).eval() if refiner is not None else None
        self.refiner_cfg = refiner_cfg
        self.inference = {**INFERENCE_DEFAULTS, **(inference or {})}
        # a bad setting fails at load, not mid-run
        _scales(self.inference["refine_scales"])
        _first_scale(self.inference["first_pass_scale"])
        _fallbacks(self.inference.get("fallback_refine", 0))
        # the checkpoint's int8 export of the refiner: {"onnx": uint8 tensor, "of": digest}
        self.refiner_int8 = refiner_int8
        self._runner: Callable[[torch.Tensor], torch.Tensor] | None = None
        self._backbone: Callable[[torch.Tensor], dict[str, torch.Tensor]] | None = None

    def _runtime(self) -> str:
        """ "onnx" or "torch", as configured and available (ORT runs on the CPU only)."""
        runtime = str(self.inference.get("runtime", "auto"))
        if runtime not in ("auto", "torch", "onnx"):
            raise InputError(f"inference.runtime: expected auto, torch or onnx, got {runtime!r}")
        if runtime == "torch" or self.device.type != "cpu":
            return "torch"
        try:
            import onnxruntime  # noqa: F401
        except ImportError:
            if runtime == "onnx":
                raise InputError(
                    "inference.runtime: onnx requested but onnxruntime is not installed"
                ) from None
            return "torch"
        return "onnx"

    @property
    def uses_onnx(self) -> bool:
        """Whether the convolutional parts run in ONNX Runtime (else all in torch)."""
        return self._runtime() == "onnx"

    def use_threads(self, threads: int) -> None:
        """Run inference on ``threads`` cores. With ONNX Runtime they go to its sessions and
        torch keeps one: the ops left in torch (RPN, RoI heads, a few ms each) ran slower on
        two threads (test set seed 303, 2 ORT threads: 102-107 ms an image with 1 torch
        thread, 111-129 ms with 2). torch's count is process-wide."""
        threads = max(1, int(threads))
        if self.uses_onnx:
            self._runner = self._backbone = None  # built again, with the new count
            self.threads = threads
            torch.set_num_threads(1)
        else:
            torch.set_num_threads(threads)

    def refiner_runner(self) -> Callable[[torch.Tensor], torch.Tensor]:
        """What runs the refiner: its ONNX Runtime export (built on first use) or the module."""
        assert self.refiner is not None
        if self._runtime() == "torch":
            return self.refiner
        if self._runner is None:
            from models.seam.onnx_runtime import OnnxRefiner

            self._runner = OnnxRefiner(self.refiner, self.threads, self._int8_model())
        return self._runner

    def _int8_model(self) -> bytes | None:
        """The int8 refiner to run: when the checkpoint has one made from these very weights
        and ``inference.refiner_int8`` is on; else None (float32)."""
        if not (self.refiner_int8 and self.inference.get("refiner_int8", True)):
            return None
        from models.seam.onnx_runtime import state_digest

        assert self.refiner is not None
        if self.refiner_int8.get("of") != state_digest(self.refiner):
            return None  # weights changed after it was made: it would run other weights
        return self.refiner_int8["onnx"].numpy().tobytes()

    def backbone_runner(self) -> Callable[[torch.Tensor], dict[str, torch.Tensor]]:
        """What runs the detector's backbone: its ONNX Runtime export or the module."""
        if self._runtime() == "torch":
            return self.detector.backbone
        if self._backbone is None:
            from models.seam.onnx_runtime import OnnxBackbone

            self._backbone = OnnxBackbone(self.detector.backbone, self.threads)
        return self._backbone

    def _detect(self, x: torch.Tensor) -> dict[str, torch.Tensor]:
        """torchvision's GeneralizedRCNN.forward (eval), with the backbone swappable."""
        det = self.detector
        original = [(int(x.shape[-2]), int(x.shape[-1]))]
        images, _ = det.transform([x])
        features = self.backbone_runner()(images.tensors)
        proposals, _ = det.rpn(images, features)
        heads = det.roi_heads
        kept = heads.detections_per_img
        if self._rough_limit() == 1:
            # rough() keeps the best detection only, and the mask head's cost grows with the
            # detections it is run on: 1 instead of 10 is ~5 ms an image (same detections)
            heads.detections_per_img = 1
        try:
            detections, _ = heads(features, proposals, images.image_sizes)
        finally:
            heads.detections_per_img = kept
        return det.transform.postprocess(detections, images.image_sizes, original)[0]

    def _rough_limit(self) -> int:
        """How many rough detections rough() returns: those refined always, and the fallbacks
        (refined only while no refined one reaches the operating threshold)."""
        inf = self.inference
        refining = bool(inf["refine"]) and self.refiner is not None
        fallback = _fallbacks(inf.get("fallback_refine", 0)) if refining else 0
        return int(inf["max_refine"]) + fallback

    @property
    def score_threshold(self) -> float:
        return float(self.inference["score_threshold"])

    @classmethod
    def from_checkpoint(
        cls, ckpt: dict[str, Any], path: str | os.PathLike[str], device: str | torch.device = "cpu"
    ) -> SeamSegmenter:
        cfg = ckpt.get("config") or {}
        arch = ckpt.get("architecture") or "mobilenet_v3_fpn_cpu"
        detector = build_segmenter(architecture=arch, **cfg.get("detector", {}))
        load_state_checked(detector, ckpt["model"], path, "model")
        rcfg = RefinerConfig(**cfg.get("refiner", {}))
        refiner = None
        if ckpt.get("refiner"):
            refiner = RefinerNet.from_config(rcfg)
            load_state_checked(refiner, ckpt["refiner"], path, "refiner")
        int8 = ckpt.get("refiner_int8") if refiner is not None else None
        return cls(detector, refiner, rcfg, cfg.get("inference"), device, refiner_int8=int8)

    @classmethod
    def load(
        cls, path: str | os.PathLike[str] | None = None, device: str | torch.device = "cpu"
    ) -> SeamSegmenter:
        """Load shipped weights (default ``models/weights/seam.pt``) or a training checkpoint."""
        p = Path(path) if path is not None else DEFAULT_WEIGHTS
        return cls.from_checkpoint(load_checkpoint(p), p, device)

    @torch.no_grad()
    def rough(
        self, image_bgr: np.ndarray
    ) -> list[tuple[np.ndarray, float, tuple[float, float, float, float]]]:
        """Detector (mask, score, box) at full resolution after mask NMS, best first."""
        inf = self.inference
        h, w = image_bgr.shape[:2]
        small, _ = detector_input(image_bgr, int(inf["detector_max_side"]))
        x = torch.from_numpy(small).to(self.device).permute(2, 0, 1).float() / 255.0
        out = self._detect(x)
        scores = out["scores"].cpu().numpy()
        keep = scores >= float(inf["min_score"])
        boxes = out["boxes"][keep].cpu().numpy() * (w / small.shape[1])
        probs = out["masks"][keep, 0].cpu().numpy()
        scores = scores[keep]
        # The rough mask only has to show where the seam runs. Early in training (and on an
        # unfamiliar domain) the 28x28 head spreads a thin strip's probability thinly — its peak
        # can sit at 0.1 — so the mask is cut at half its own peak when that is below 0.5.
        small_masks = [p >= min(0.5, 0.5 * float(p.max())) for p in probs]
        kept = _mask_nms(small_masks, float(inf["nms_iou"]))[: self._rough_limit()]
        result = []
        for i in kept:
            cut = min(0.5, 0.5 * float(probs[i].max()))
            full = cv2.resize(probs[i], (w, h), interpolation=cv2.INTER_LINEAR) >= cut
            if full.any() and cut > 0:
                result.append((full, float(scores[i]), tuple(float(v) for v in boxes[i])))
        return result

    @torch.no_grad()
    def predict(
        self, image_bgr: np.ndarray, *, refine: bool | None = None, passes: int | None = None
    ) -> list[Detection]:
        """Seams in one BGR image, best first. ``refine``/``passes`` override the config (to
        measure what each stage adds)."""
        inf = self.inference
        do_refine = (inf["refine"] if refine is None else refine) and self.refiner is not None
        n_pass = int(inf["refine_passes"] if passes is None else passes)
        dets: list[Detection] = []
        first = int(inf["max_refine"])
        for k, (mask, score, box) in enumerate(self.rough(image_bgr)):
            if k >= first and (not do_refine or any(d.score >= self.score_threshold for d in dets)):
                break  # a fallback is refined only while no refined detection is confident
            if do_refine:
                assert self.refiner is not None
                candidates = None
                if inf["axis_search"] and elongation(mask) < float(inf["search_below_elongation"]):
                    candidates = box_axes(box)
                mask, mean_prob = refine_mask(
                    self.refiner_runner(),
                    image_bgr,
                    mask,
                    self.refiner_cfg,
                    device=self.device,
                    passes=n_pass,
                    candidates=candidates,
                    full_line_passes=bool(inf["full_line_passes"]),
                    last_pass_flips=int(inf.get("refine_flips", 1)),
                    last_pass_scales=_scales(inf["refine_scales"]),
                    first_pass_scale=_first_scale(inf["first_pass_scale"]),
                    max_gap_px=None if inf["max_gap_px"] is None else float(inf["max_gap_px"]),
                )
                if not mask.any():
                    continue  # the full-resolution look found no seam there
                score = refined_score(mask, mean_prob, float(inf["full_length_px"]))
            dets.append(Detection(mask, score, mask_box(mask)))
        dets.sort(key=lambda d: -d.score)  # refined scores, not the detector's, rank them
        kept = _mask_nms([d.mask for d in dets], float(inf["nms_iou"]))
        return [dets[i] for i in kept]

    @torch.no_grad()
    def along_line(
        self,
        image_bgr: np.ndarray,
        start_px: tuple[float, float] | np.ndarray,
        end_px: tuple[float, float] | np.ndarray,
        *,
        min_area_px: int = 12,
    ) -> list[Detection]:
        """Flash along a line already known to hold the seam (the one the cycle just cut),
        one detection per connected piece, scored by the refiner's mean probability over it,
        best first.

        Why: what a pass leaves is slivers and specks. The detector, trained on whole seams,
        often proposes none of them, and ``refined_score``'s length factor would gate out any
        it did. Here the refiner looks along the whole line (its crop spans the line across the
        image, +-``crop_height / 2`` px to each side), as in its first pass."""
        if self.refiner is None:
            return []
        h, w = image_bgr.shape[:2]
        p0 = np.asarray(start_px, dtype=np.float64)
        p1 = np.asarray(end_px, dtype=np.float64)
        length = float(np.linalg.norm(p1 - p0))
        if not (np.all(np.isfinite(p0)) and np.all(np.isfinite(p1))) or length < 1.0:
            raise InputError(f"along_line: expected two distinct finite points, got {p0}, {p1}")
        d = (p1 - p0) / length
        c = (p0 + p1) / 2
        axis = Axis(float(c[0]), float(c[1]), float(d[0]), float(d[1]), -length / 2, length / 2)
        frame = frame_for_axis(axis, w, h, self.refiner_cfg, full_line=True)
        prob = run_frame(self.refiner_runner(), image_bgr, frame, self.device)
        mask = (prob > self.refiner_cfg.threshold).astype(np.uint8)
        n, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
        dets = []
        for k in range(1, n):
            if stats[k, cv2.CC_STAT_AREA] < min_area_px:
                continue
            piece = labels == k
            dets.append(Detection(piece, float(prob[piece].mean()), mask_box(piece)))
        return sorted(dets, key=lambda det: -det.score)
