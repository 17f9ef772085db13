"""Seam segmentation under other cameras' image processing: the shipped model on the
independent renderer's bench set (bench_segment_alt's, datasets.synthetic.alt_wrist seed 1),
each image changed the way another camera or its settings would change it — sharpening,
gamma, a white-balance cast, more sensor noise, a softer lens, low contrast, a monochrome
sensor, heavy JPEG.

    python -m bench.run_all --only segment_camera

Why: the hidden wrist set comes from a renderer and a "camera" we never see. Where a change
like these costs AP50 or flags negatives, the model leans on our renderers' look, and the
training augmentations should cover it. Each variant is written once under the git-ignored
``runs/bench_segment_camera/`` (the annotations are the base set's: every change keeps the
geometry).
"""

from __future__ import annotations

import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

import cv2
import numpy as np

import models.seam  # noqa: F401  (OMP_WAIT_POLICY before torch)

ROOT = Path(__file__).resolve().parents[1]
Change = Callable[[np.ndarray, np.random.Generator], np.ndarray]


def _sharpen(im: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    return im + 1.0 * (im - cv2.GaussianBlur(im, (0, 0), 1.2))  # unsharp mask, amount 1


def _soft(im: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    h, w = im.shape[:2]
    small = cv2.resize(im, (int(w * 0.6), int(h * 0.6)), interpolation=cv2.INTER_AREA)
    return cv2.resize(small, (w, h), interpolation=cv2.INTER_LINEAR)  # 60 % of the resolution


def _jpeg_50(im: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    _, buf = cv2.imencode(
        ".jpg", np.clip(im, 0, 255).astype(np.uint8), [cv2.IMWRITE_JPEG_QUALITY, 50]
    )
    return cv2.imdecode(buf, cv2.IMREAD_COLOR).astype(np.float32)


def _mono(im: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    grey = cv2.cvtColor(np.clip(im, 0, 255).astype(np.uint8), cv2.COLOR_BGR2GRAY)
    return np.repeat(grey[..., None], 3, 2).astype(np.float32)


CHANGES: dict[str, Change] = {
    "sharpened": _sharpen,
    "gamma_1.5": lambda im, rng: 255 * (im / 255) ** 1.5,
    "gamma_0.67": lambda im, rng: 255 * (im / 255) ** 0.67,
    "white_balance_cast": lambda im, rng: im * np.array([0.85, 1.0, 1.15]),  # BGR: warm
    "noise_sigma_7": lambda im, rng: im + rng.normal(0.0, 7.0, im.shape),
    "soft_lens": _soft,
    "contrast_0.6": lambda im, rng: 128 + 0.6 * (im - 128),
    "monochrome": _mono,
    "jpeg_50": _jpeg_50,
}


def write_variant(base: Path, out: Path, name: str) -> Path:
    """``base`` set with every image changed by ``CHANGES[name]`` (written once)."""
    if (out / "annotations.json").is_file():
        return out
    tmp = out.with_name(out.name + ".part")
    shutil.rmtree(tmp, ignore_errors=True)
    (tmp / "images").mkdir(parents=True)
    rng = np.random.default_rng(0)
    for f in sorted((base / "images").iterdir()):
        im = cv2.imread(str(f), cv2.IMREAD_COLOR).astype(np.float32)
        changed = np.clip(CHANGES[name](im, rng), 0, 255).astype(np.uint8)
        target = tmp / "images" / f.name
        # the base set's own format: its JPEGs at quality 95, its PNGs lossless
        params = [cv2.IMWRITE_JPEG_QUALITY, 95] if f.suffix.lower() in (".jpg", ".jpeg") else []
        if not cv2.imwrite(str(target), changed, params):
            raise OSError(f"{target}: could not write the image")
    shutil.copy(base / "annotations.json", tmp / "annotations.json")
    shutil.rmtree(out, ignore_errors=True)
    tmp.rename(out)
    return out


def _row(m: dict[str, Any]) -> dict[str, Any]:
    s = m["segm"]
    return {
        "AP50": round(s["AP50"], 4),
        "AP75": round(s["AP75"], 4),
        "AP90": round(s["at_iou"]["0.90"], 4),
        "mean_iou": round(m["mean_iou"], 4),
        "missed_seams": m["missed_seams"],
        "false_positive_images": m["false_positive_images"],
        "negatives": m["negatives"],
    }


def main(out_dir: Path) -> dict[str, Any]:
    from bench.bench_segment_alt import BENCH_N, BENCH_SEED
    from datasets.synthetic.alt_wrist import write_alt_wrist_set
    from models.seam.data import load_dataset
    from models.seam.evaluate import evaluate_segmenter
    from models.seam.infer import DEFAULT_WEIGHTS, SeamSegmenter

    base = ROOT / "runs" / "bench_segment_alt_data"
    if not (base / "annotations.json").is_file():
        write_alt_wrist_set(base, n=BENCH_N, seed=BENCH_SEED)
    seg = SeamSegmenter.load(DEFAULT_WEIGHTS)
    seg.use_threads(2)
    rows = {"unchanged": _row(evaluate_segmenter(seg, load_dataset(base)))}
    for name in CHANGES:
        data = write_variant(base, ROOT / "runs" / "bench_segment_camera" / name, name)
        rows[name] = _row(evaluate_segmenter(seg, load_dataset(data)))
        print(f"[segment_camera] {name}: {rows[name]}", flush=True)
    return {
        "weights": str(DEFAULT_WEIGHTS),
        "data": {
            "generator": "datasets.synthetic.alt_wrist",
            "seed": BENCH_SEED,
            "images": BENCH_N,
        },
        "variants": rows,
        "worst_AP50": min(r["AP50"] for r in rows.values()),
        "most_false_positive_images": max(r["false_positive_images"] for r in rows.values()),
    }
