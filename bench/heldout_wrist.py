"""A third wrist-camera renderer, kept out of every training recipe: a held-out check.

Why: ``datasets.synthetic.alt_wrist`` was written as a proxy for issue 3's hidden renderer, but
the shipped model has been trained on it since stage 5, so it no longer measures zero-shot
generalisation. This renderer is written separately again (it imports neither ``scene``/
``render`` nor ``alt_wrist``; it shares only the COCO writing, ``datasets.synthetic.coco_out``),
from the hidden set's description only, with its own choices where the description is silent:
an orthographic view of a frame corner (two foil bars meeting on the miter, grain along each
bar, a dark table beyond), the flash a strip along the miter 2-5 mm wide whose centre wavers and
whose width varies, drawn either as a plain strip of paint or as a lit rounded bead, in the PVC
core's colour or the foil's own; about 15 % negatives showing only the weld line; defocus, a
light gradient, vignetting, noise and JPEG.

**Never train on it** (nor on anything drawn from it): its figure means something only while no
model has seen its images. ``bench.bench_segment_heldout`` scores the shipped model on it.

The truth is the flash's analytic coverage >= 0.5 (COCO RLE), the image composited with the same
coverage; layout and fields as the other wrist sets (``models.seam.data.load_dataset`` reads it).
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from app.io_utils import write_json
from datasets.synthetic.coco_out import seam_annotation, set_root, write_encoded

WIDTH, HEIGHT = 640, 480
NEGATIVE_SHARE = 0.15
# BGR 0..255
FOILS = {
    "white": (232, 234, 234),
    "cream": (200, 222, 230),
    "grey": (158, 156, 150),
    "anthracite": (70, 64, 60),
    "golden_oak": (60, 125, 180),
    "walnut": (40, 62, 95),
    "mahogany": (38, 48, 112),
    "light_oak": (120, 172, 208),
}
WOOD = ("golden_oak", "walnut", "mahogany", "light_oak")
CORES = {"white": (236, 238, 238), "cream": (196, 218, 228), "grey": (150, 150, 148)}


def heldout_sample(seed: int, index: int) -> tuple[np.ndarray, np.ndarray, dict[str, Any]]:
    """Image ``index`` of set ``seed``: (BGR uint8 HxWx3, bool mask HxW, per-image record)."""
    rng = np.random.default_rng([seed, index, 0x4E1D])
    foil = str(rng.choice(list(FOILS)))
    base = np.array(FOILS[foil], np.float64) * rng.uniform(0.85, 1.1)
    ppm = rng.uniform(3.2, 4.8)  # px per mm
    bar = rng.uniform(55, 80) * ppm  # profile face width, px
    yaw = rng.uniform(0, 2 * math.pi)
    rot = np.array([[math.cos(yaw), -math.sin(yaw)], [math.sin(yaw), math.cos(yaw)]])
    mid = np.array([WIDTH / 2, HEIGHT / 2]) + rng.normal(0, 25, 2)
    corner = mid - rot @ np.array([bar / 2, bar / 2])
    yy, xx = np.mgrid[0:HEIGHT, 0:WIDTH].astype(np.float64)
    lx = (xx - corner[0]) * rot[0, 0] + (yy - corner[1]) * rot[1, 0]  # along bar 1, px
    ly = (xx - corner[0]) * rot[0, 1] + (yy - corner[1]) * rot[1, 1]  # along bar 2, px

    def inside(v: np.ndarray) -> np.ndarray:
        return np.clip(v + 0.5, 0, 1)

    on_1 = inside(lx) * inside(ly) * inside(bar - ly) * inside(lx - ly + 0.5)
    on_2 = inside(lx) * inside(ly) * inside(bar - lx) * (1 - inside(lx - ly + 0.5))
    img = np.zeros((HEIGHT, WIDTH, 3))
    img[:] = np.array([30, 32, 35]) * rng.uniform(0.5, 2.0)
    for cover, along, across in ((on_1, lx, ly), (on_2, ly, lx)):
        colour = np.broadcast_to(base, img.shape).copy()
        if foil in WOOD:
            f = rng.uniform(0.15, 0.5)
            grain = np.sin(across * f + 2.0 * np.sin(along * 0.01 + rng.uniform(0, 6)))
            colour *= (1 + 0.12 * grain)[..., None]
        else:
            colour *= (1 + 0.02 * np.sin(across * rng.uniform(0.02, 0.1)))[..., None]
        img = img * (1 - cover[..., None]) + colour * cover[..., None]
    face = np.clip(on_1 + on_2, 0, 1)

    s = (lx + ly) / math.sqrt(2)  # along the miter, px from the outer corner
    t = (lx - ly) / math.sqrt(2)  # across it
    length = bar * math.sqrt(2)
    negative = bool(rng.random() < NEGATIVE_SHARE)
    amp = rng.uniform(0.05, 0.4) * ppm
    lam = rng.uniform(10, 60) * ppm
    phase = rng.uniform(0, 2 * math.pi)
    w0 = rng.uniform(2.0, 5.0) * ppm
    w_var = rng.uniform(0.05, 0.25)
    w_lam = rng.uniform(20, 80) * ppm
    w_phase = rng.uniform(0, 2 * math.pi)
    s0, s1 = -rng.uniform(0, 2) * ppm, length + rng.uniform(0, 2) * ppm
    look = "none"
    cov = np.zeros((HEIGHT, WIDTH))
    if negative:
        groove = np.exp(-(t**2) / (2 * 0.6**2)) * ((s > 0) & (s < length))
        img *= (1 - rng.uniform(0.1, 0.3) * groove)[..., None]
    else:
        centre = amp * np.sin(2 * math.pi * s / lam + phase)
        half = w0 / 2 * (1 + w_var * np.sin(2 * math.pi * s / w_lam + w_phase))
        signed = np.minimum(half - np.abs(t - centre), np.minimum(s - s0, s1 - s))
        cov = np.clip(signed + 0.5, 0, 1) * np.clip(face + (np.abs(t) < 3 * ppm), 0, 1)
        if foil in WOOD or rng.random() < 0.5:
            core = np.array(CORES[str(rng.choice(list(CORES)))], np.float64)
        else:
            core = base.copy()
        core *= rng.uniform(0.9, 1.05)
        u = np.clip((t - centre) / np.maximum(half, 1e-3), -1, 1)
        if rng.random() < 0.5:
            look = "paint"
            flash = core * (1 + rng.uniform(-0.08, 0.08) * u)[..., None]
        else:
            look = "bead"
            height = np.sqrt(np.clip(1 - u**2, 0, 1))
            slope = -u / np.maximum(height, 0.15)
            tilt = rng.uniform(-0.6, 0.6)
            flash = (
                core
                * np.clip(0.85 + 0.15 * height + 0.25 * tilt * np.tanh(slope), 0.4, 1.3)[..., None]
            )
        img = img * (1 - cov[..., None]) + flash * cov[..., None]
    mask = cov >= 0.5

    img = cv2.GaussianBlur(img.astype(np.float32), (0, 0), rng.uniform(0.5, 1.2))
    gain = (
        1
        + rng.uniform(-0.15, 0.15) * (xx / WIDTH - 0.5)
        + rng.uniform(-0.15, 0.15) * (yy / HEIGHT - 0.5)
    )
    gain *= 1 - rng.uniform(0, 0.5) * (
        ((xx - WIDTH / 2) / WIDTH) ** 2 + ((yy - HEIGHT / 2) / HEIGHT) ** 2
    )
    img = img * (gain * rng.uniform(0.8, 1.15))[..., None]
    img = img + rng.normal(0, rng.uniform(1.5, 6), img.shape)
    bgr = np.clip(img, 0, 255).astype(np.uint8)

    ss = np.arange(max(s0, 0.0), min(s1, length), 1.0)
    cl = amp * np.sin(2 * math.pi * ss / lam + phase)
    lx_c, ly_c = (ss + cl) / math.sqrt(2), (ss - cl) / math.sqrt(2)
    uv = corner + np.stack([lx_c, ly_c], 1) @ rot.T
    ok = (uv[:, 0] >= 0) & (uv[:, 0] <= WIDTH - 1) & (uv[:, 1] >= 0) & (uv[:, 1] <= HEIGHT - 1)
    record = {
        "negative": negative or int(mask.sum()) < 30,
        "colour": foil,
        "mm_per_px": 1.0 / ppm,
        "flash_width_mm": 0.0 if negative else w0 / ppm,
        "flash_look": look,
        "jpeg_quality": int(rng.integers(60, 96)),
        "centerline_px": uv[ok].tolist(),
    }
    return bgr, mask, record


def write_heldout_set(out: str | os.PathLike[str], n: int, seed: int) -> Path:
    """Write ``n`` held-out close-ups as a COCO set under ``out``; returns annotations.json."""
    root = set_root(out, n)
    images: list[dict[str, Any]] = []
    annotations: list[dict[str, Any]] = []
    for k in range(n):
        bgr, mask, rec = heldout_sample(seed, k)
        name = f"{k:06d}.jpg"
        write_encoded(root / "images" / name, bgr, [cv2.IMWRITE_JPEG_QUALITY, rec["jpeg_quality"]])
        keys = ("mm_per_px", "negative", "colour", "flash_width_mm", "flash_look", "jpeg_quality")
        images.append(
            {"id": k + 1, "file_name": name, "width": WIDTH, "height": HEIGHT}
            | {key: rec[key] for key in keys}
            | {"seam_line_px": rec["centerline_px"]}
        )
        if rec["negative"]:
            continue
        annotations.append(
            seam_annotation(
                len(annotations) + 1, k + 1, mask, rec["centerline_px"], rec["mm_per_px"]
            )
        )
    coco = {
        "info": {"description": "held-out wrist renderer (never train on it)", "seed": seed},
        "images": images,
        "annotations": annotations,
        "categories": [{"id": 1, "name": "seam", "supercategory": "weld"}],
    }
    return write_json(root / "annotations.json", coco)
