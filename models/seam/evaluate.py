"""COCO mask AP (pycocotools) of a seam segmenter, mean IoU of matched seams, false positives.

AP is pycocotools' own: 101-point interpolated precision, maxDets 100, area "all". ``at_iou``
gives the single-threshold AP at 0.50, 0.60, 0.75, 0.80 and 0.90 (the table of the original
work); each is the precision slice of that IoU threshold, which is what COCOeval computes when
``params.iouThrs`` holds that threshold alone (a test checks the two agree).

AP ranks every detection down to the model's ``min_score``; ``false_positive_images`` and
``mean_iou`` use only detections at or above the operating ``score_threshold`` — the ones the
cleaning cycle would act on.
"""

from __future__ import annotations

import contextlib
import io
import math
import time
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from app.io_utils import read_image, write_image, write_json
from models.seam.data import SeamDataset, encode_mask

AT_IOU = ("0.50", "0.60", "0.75", "0.80", "0.90")


def _coco(gt: dict[str, Any]) -> Any:
    from pycocotools.coco import COCO

    coco = COCO()
    coco.dataset = gt
    with contextlib.redirect_stdout(io.StringIO()):
        coco.createIndex()
    return coco


def coco_eval(
    gt: dict[str, Any],
    results: list[dict[str, Any]],
    iou_type: str = "segm",
    iou_thrs: list[float] | None = None,
) -> Any:
    """Run COCOeval (evaluate/accumulate/summarize, output silenced); None if no results."""
    from pycocotools.cocoeval import COCOeval

    if not results:
        return None
    gt_coco = _coco(gt)
    with contextlib.redirect_stdout(io.StringIO()):
        # loadRes adds keys to the dicts it is given (bbox as an array): give it copies
        dt_coco = gt_coco.loadRes([dict(r) for r in results])
        ev = COCOeval(gt_coco, dt_coco, iou_type)
        if iou_thrs is not None:
            ev.params.iouThrs = np.asarray(iou_thrs, dtype=np.float64)
        ev.evaluate()
        ev.accumulate()
        ev.summarize()
    return ev


def _ap_at(ev: Any, thr: float) -> float:
    """AP at one IoU threshold from an accumulated COCOeval (area all, maxDets 100)."""
    t = int(np.argmin(np.abs(ev.params.iouThrs - thr)))
    if abs(ev.params.iouThrs[t] - thr) > 1e-6:
        raise ValueError(f"IoU threshold {thr} not among {ev.params.iouThrs}")
    m = list(ev.params.maxDets).index(100)
    p = ev.eval["precision"][t, :, :, 0, m]
    valid = p[p > -1]
    return float(valid.mean()) if valid.size else -1.0


def segm_summary(gt: dict[str, Any], results: list[dict[str, Any]]) -> dict[str, Any]:
    """{"AP", "AP50", "AP75", "at_iou": {...}} for seam masks (0 everywhere with no results)."""
    ev = coco_eval(gt, results, "segm")
    if ev is None:
        return {"AP": 0.0, "AP50": 0.0, "AP75": 0.0, "at_iou": dict.fromkeys(AT_IOU, 0.0)}
    return {
        "AP": float(ev.stats[0]),
        "AP50": float(ev.stats[1]),
        "AP75": float(ev.stats[2]),
        "at_iou": {k: _ap_at(ev, float(k)) for k in AT_IOU},
    }


def segm_by_kind(
    gt: dict[str, Any], results: list[dict[str, Any]], partly_cleaned: dict[int, bool | None]
) -> dict[str, Any]:
    """``segm_summary`` apart for whole seams (with the negatives) and for partly cleaned
    ones (what a pass left: slivers beside a knife trace, the hardest masks to trace), from
    the images' ``partly_cleaned`` flags (an image without one counts as whole); {} when no
    image carries one."""
    if all(v is None for v in partly_cleaned.values()):
        return {}
    out: dict[str, Any] = {}
    for kind, want in (("whole_seams", False), ("partly_cleaned", True)):
        ids = {i for i, v in partly_cleaned.items() if bool(v) == want}
        anns = [a for a in gt["annotations"] if a["image_id"] in ids]
        if not anns:
            continue
        sub = dict(gt, images=[im for im in gt["images"] if im["id"] in ids], annotations=anns)
        summary = segm_summary(sub, [r for r in results if r["image_id"] in ids])
        out[kind] = {"images": len(ids), "seams": len(anns), **summary}
    return out


def _iou(a: np.ndarray, b: np.ndarray) -> float:
    union = np.logical_or(a, b).sum()
    return float(np.logical_and(a, b).sum() / union) if union else 0.0


def _overlay(image: np.ndarray, gt: np.ndarray, pred: list[np.ndarray]) -> np.ndarray:
    out = image.copy()
    for masks, colour in (([gt] if gt.any() else [], (0, 200, 0)), (pred, (0, 0, 255))):
        for m in masks:
            contours, _ = cv2.findContours(
                m.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE
            )
            cv2.drawContours(out, contours, -1, colour, 1)
    return out


WIDTH_BINS_PX = (10.0, 14.0)  # narrow / middle / wide seams (the wrist view: 7-24 px)


def seam_width_px(mask: np.ndarray) -> float:
    """A seam mask's mean width: its area over its skeleton's length (0 for an empty mask)."""
    from skimage.morphology import skeletonize

    ys, xs = np.nonzero(mask)
    if not len(ys):
        return 0.0
    # the mask's box with a 1 px border: the same skeleton, a fraction of a full image's cost
    m = np.pad(mask[ys.min() : ys.max() + 1, xs.min() : xs.max() + 1].astype(bool), 1)
    length = int(skeletonize(m).sum())
    return float(len(ys) / length) if length else 0.0


def high_iou_by_width(seams: list[dict[str, Any]], iou: float = 0.9) -> dict[str, Any]:
    """Per width bin, how many seams and the share whose best mask reaches ``iou``.

    Why: AP at 0.9 falls on the narrow strips first (half a pixel per edge is a tenth of a
    7 px seam), and a single AP figure does not say which seams a recipe gained or lost."""
    lo, hi = WIDTH_BINS_PX
    bins = {
        f"under_{lo:g}_px": (0.0, lo),
        f"{lo:g}_to_{hi:g}_px": (lo, hi),
        f"{hi:g}_px_up": (hi, math.inf),
    }
    out: dict[str, Any] = {}
    for name, (a, b) in bins.items():
        sel = [r["iou"] for r in seams if a <= r["width_px"] < b]
        out[name] = {
            "seams": len(sel),
            "share": round(sum(v >= iou for v in sel) / len(sel), 4) if sel else None,
        }
    return out


def high_iou_share(
    seams: list[dict[str, Any]], iou: float = 0.9, *, draws: int = 2000, seed: int = 0
) -> dict[str, Any] | None:
    """The share of labelled seams whose best confident mask reaches ``iou``, with a 95 %
    bootstrap interval over the images that hold seams (each resampled with its seams); None without
    seams.

    Why: AP at 0.9 is about this share (the confident masks ranked perfectly would give it;
    the bench's 200 images: share 0.821, AP90 0.806), and between whole seams (~0.9 of them
    reach it) and partly cleaned ones (~0.3) a small set's figure is mostly which seams it
    drew: the bench's 60 images said AP90 0.901, 500 fresh images 0.80-0.84. The interval says
    how far another set of the same size may land."""
    images: dict[str, list[bool]] = {}
    for r in seams:
        images.setdefault(str(r["image"]), []).append(float(r["iou"]) >= iou)
    if not images:
        return None
    hits = np.array([sum(v) for v in images.values()], float)
    counts = np.array([len(v) for v in images.values()], float)
    rng, m = np.random.default_rng(seed), len(hits)
    chunk = max(1, 1_000_000 // m)  # draws at a time: a 10,000-image set stays at ~8 MB each
    shares = []
    for start in range(0, draws, chunk):
        pick = rng.integers(0, m, (min(chunk, draws - start), m))
        shares.append(hits[pick].sum(1) / counts[pick].sum(1))
    lo, hi = np.percentile(np.concatenate(shares), [2.5, 97.5])
    return {
        "iou": iou,
        "seams": int(counts.sum()),
        "images_with_seams": len(hits),
        "share": round(float(hits.sum() / counts.sum()), 4),
        "bootstrap_95": [round(float(lo), 4), round(float(hi), 4)],
    }


def coco_result(image_id: int, det: Any) -> dict[str, Any]:
    """One detection (``mask``, ``score``, ``box`` x1 y1 x2 y2) as a COCO results entry."""
    x1, y1, x2, y2 = det.box
    return {
        "image_id": image_id,
        "category_id": 1,
        "segmentation": encode_mask(det.mask),
        "score": float(det.score),
        "bbox": [x1, y1, x2 - x1, y2 - y1],
    }


def evaluate_segmenter(
    segmenter: Any,
    dataset: SeamDataset,
    *,
    out_dir: str | Path | None = None,
    worst: int = 8,
    refine: bool | None = None,
    passes: int | None = None,
    progress: bool = False,
) -> dict[str, Any]:
    """Predict every image of ``dataset`` and score it; overlays of the worst images in
    ``out_dir/overlays`` (green truth, red prediction) and every labelled seam's image, best IoU
    and mean width in ``out_dir/seams.json`` when ``out_dir`` is given."""
    thr = segmenter.score_threshold
    results: list[dict[str, Any]] = []
    per_image: list[tuple[float, int]] = []
    ious: list[float] = []
    seams: list[dict[str, Any]] = []  # each labelled seam: its image, best IoU, mean width
    missed = fp_images = negatives = 0
    times: list[float] = []
    samples = dataset.samples
    if progress:
        from tqdm import tqdm

        samples = tqdm(samples, desc="evaluate", unit="img", leave=False)
    if dataset.samples:  # the first call pays one-off kernel set-up; keep it out of ms_per_image
        segmenter.predict(read_image(dataset.samples[0].path), refine=refine, passes=passes)
    for idx, s in enumerate(samples):
        image = read_image(s.path)
        t0 = time.perf_counter()
        dets = segmenter.predict(image, refine=refine, passes=passes)
        times.append(time.perf_counter() - t0)
        results += [coco_result(s.image_id, d) for d in dets]
        confident = [d.mask for d in dets if d.score >= thr]
        gts = s.masks()
        badness = 0.0
        if len(gts) == 0:
            negatives += 1
            if confident:
                fp_images += 1
                badness = 1.0
        for g in gts:
            best = max((_iou(g.astype(bool), m) for m in confident), default=0.0)
            seams.append(
                {
                    "image": s.file_name,
                    "iou": round(best, 4),
                    "width_px": round(seam_width_px(g), 2),
                }
            )
            if best >= 0.5:
                ious.append(best)
            else:
                missed += 1
            badness = max(badness, 1.0 - best)
        per_image.append((badness, idx))
    gt = dataset.coco_ground_truth()
    metrics: dict[str, Any] = {
        "images": len(dataset),
        "segm": segm_summary(gt, results),
        "segm_by_kind": segm_by_kind(
            gt, results, {s.image_id: s.partly_cleaned for s in dataset.samples}
        ),
        "mean_iou": float(np.mean(ious)) if ious else 0.0,
        "iou_0.90_by_width": high_iou_by_width(seams),
        "iou_0.90_share": high_iou_share(seams),
        "matched_seams": len(ious),
        "missed_seams": missed,
        "negatives": negatives,
        "false_positive_images": fp_images,
        "score_threshold": thr,
        "ms_per_image": float(1000 * np.mean(times)) if times else 0.0,
    }
    if out_dir is not None:
        out = Path(out_dir)
        per_image.sort(reverse=True)
        for badness, idx in per_image[:worst]:
            s = dataset.samples[idx]
            image = read_image(s.path)
            dets = segmenter.predict(image, refine=refine, passes=passes)
            gts = s.masks()
            union = gts.max(0).astype(bool) if len(gts) else np.zeros(image.shape[:2], bool)
            pred = [d.mask for d in dets if d.score >= thr]
            name = f"{Path(s.file_name).stem}_bad{badness:.2f}.png"
            write_image(out / "overlays" / name, _overlay(image, union, pred))
        write_json(out / "metrics.json", metrics)
        write_json(out / "seams.json", seams)
    return metrics


def choose_score_threshold(
    segmenter: Any,
    dataset: SeamDataset,
    *,
    max_negative_fp: float | None = None,
    min_iou: float = 0.5,
) -> dict[str, Any]:
    """The operating point: the score threshold with the fewest wrong answers on a tuning set —
    a missed seam (flash left on the frame), a seam reported on a clean corner, and a stray
    detection beside a seam each count one — optionally with at most ``max_negative_fp`` of the
    seam-free images flagged. Run on a tuning set, never the test set.

    Why not "at most 5 % of clean corners flagged" by default: on our renderer's hard negatives
    (cleaned weld lines and knife traces) that gate rose to 0.945 and left a third of the seams
    unfound, and a seam left uncut is the worse fault for the line.

    Returns ``{"threshold", "found", "seams", "fp_images", "negatives", "false_on_seam_images"}``.
    """
    matched: list[float] = []  # best matching detection's score per seam (0 when none)
    stray: list[tuple[bool, float]] = []  # (image is negative, max score of non-matching)
    for s in dataset.samples:
        dets = segmenter.predict(read_image(s.path))
        gts = [g.astype(bool) for g in s.masks()]
        used: set[int] = set()
        for g in gts:
            best, best_i = 0.0, -1
            for i, d in enumerate(dets):
                if _iou(g, d.mask) >= min_iou and d.score > best:
                    best, best_i = d.score, i
            matched.append(best)
            used.add(best_i)
        others = [d.score for i, d in enumerate(dets) if i not in used]
        stray.append((len(gts) == 0, max(others, default=0.0)))
    negatives = sum(1 for neg, _ in stray if neg)
    # exact scores: a rounded candidate can fall just above the score it stands for
    candidates = [*sorted({v for v in matched + [v for _, v in stray] if v > 0}), 1.01]
    # A threshold in (candidates[k-1], candidates[k]] gives the answers of candidates[k]; among
    # the runs of such intervals with the fewest wrong answers the widest wins, and the
    # threshold sits in its middle: the largest margin on both sides, not at a stray's score.

    def answers(thr: float) -> dict[str, Any]:
        return {
            "found": sum(1 for v in matched if v >= thr),
            "seams": len(matched),
            "fp_images": sum(1 for neg, v in stray if neg and v >= thr),
            "negatives": negatives,
            "false_on_seam_images": sum(1 for neg, v in stray if not neg and v >= thr),
        }

    costs: list[float] = []
    for thr in candidates:
        a = answers(thr)
        fp_neg = a["fp_images"]
        allowed = max_negative_fp is None or not negatives or fp_neg <= max_negative_fp * negatives
        wrong = (a["seams"] - a["found"]) + fp_neg + a["false_on_seam_images"]
        costs.append(wrong if allowed else math.inf)
    best_cost = min(costs)  # 1.01 admits nothing, so it always qualifies
    best_run, best_width, k = (0, 0), -1.0, 0
    while k < len(candidates):
        if costs[k] != best_cost:
            k += 1
            continue
        start = k
        while k + 1 < len(candidates) and costs[k + 1] == best_cost:
            k += 1
        low = candidates[start - 1] if start > 0 else 0.0
        if candidates[k] - low > best_width:
            best_run, best_width = (start, k), candidates[k] - low
        k += 1
    start, end = best_run
    low = candidates[start - 1] if start > 0 else 0.0
    threshold = round((low + min(candidates[end], 1.0)) / 2, 4)
    return {"threshold": threshold, **answers(threshold)}
