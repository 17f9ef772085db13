"""Tiny synthetic seam sets for tests: curved strips drawn with OpenCV on textured backgrounds.

Not a renderer — just enough structure (a thin curved strip of a slightly different shade, at
any angle) to exercise readers, training, evaluation and the CLI.
"""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np

from models.seam.data import encode_mask


def draw_sample(
    rng: np.random.Generator, width: int, height: int, negative: bool
) -> tuple[np.ndarray, np.ndarray]:
    """(BGR image, uint8 mask) with one curved strip unless ``negative``."""
    base = rng.uniform(60, 220, size=3)
    noise = cv2.GaussianBlur(rng.normal(0, 1, (height, width)).astype(np.float32), (0, 0), 3)
    img = base[None, None, :] + 25 * noise[..., None] + rng.normal(0, 4, (height, width, 3))
    mask = np.zeros((height, width), np.uint8)
    if not negative:
        a = rng.uniform(0, np.pi)
        c = np.array([width / 2, height / 2]) + rng.uniform(-0.15, 0.15, 2) * [width, height]
        d = np.array([np.cos(a), np.sin(a)])
        n = np.array([-d[1], d[0]])
        half = 0.6 * max(width, height)
        t = np.linspace(-half, half, 60)
        bend = rng.uniform(-0.08, 0.08) * width * (1 - (t / half) ** 2)
        pts = c + t[:, None] * d + bend[:, None] * n
        thick = max(2, round(rng.uniform(0.012, 0.035) * width))
        cv2.polylines(mask, [np.round(pts * 4).astype(np.int32)], False, 1, thick, cv2.LINE_8, 2)
        shade = rng.choice([-1, 1]) * rng.uniform(25, 60)
        img = img + (mask[..., None] * shade)
    return np.clip(img, 0, 255).astype(np.uint8), mask


def make_strip_set(
    out: Path, n: int, seed: int, width: int = 160, height: int = 120, negatives: float = 0.15
) -> Path:
    """A COCO set (RLE masks) of ``n`` images under ``out``; returns ``out``."""
    rng = np.random.default_rng(seed)
    (out / "images").mkdir(parents=True, exist_ok=True)
    images, anns = [], []
    for i in range(n):
        neg = i > 0 and rng.random() < negatives
        img, mask = draw_sample(rng, width, height, neg)
        name = f"{i:04d}.png"
        cv2.imwrite(str(out / "images" / name), img)
        images.append({"id": i + 1, "file_name": name, "width": width, "height": height})
        if mask.any():
            rle = encode_mask(mask)
            ys, xs = np.nonzero(mask)
            anns.append(
                {
                    "id": len(anns) + 1,
                    "image_id": i + 1,
                    "category_id": 1,
                    "segmentation": rle,
                    "area": int(mask.sum()),
                    "bbox": [
                        int(xs.min()),
                        int(ys.min()),
                        int(np.ptp(xs)) + 1,
                        int(np.ptp(ys)) + 1,
                    ],
                    "iscrowd": 0,
                }
            )
    coco = {"images": images, "annotations": anns, "categories": [{"id": 1, "name": "seam"}]}
    (out / "annotations.json").write_text(json.dumps(coco))
    return out
