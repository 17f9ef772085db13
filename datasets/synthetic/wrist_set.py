"""Wrist-camera data set: COCO instance segmentation of the flash seam in close-ups.

Layout (contract in DESIGN.md)::

    OUT/images/000000.png | .jpg ...
    OUT/annotations.json    COCO: category "seam" (id 1); masks as RLE (pycocotools); per
                            annotation also "centerline_px" [[u, v], ...] and "mm_per_px";
                            per image "seam_line_px": where the seam runs, or ran before it
                            was cleaned (negatives too)

About 15 % of the images are cleaned corners (no flash: either never flashed, or flash removed by
a pass along its centerline so knife traces remain) and carry no annotation; about 10 % are
seen after an imperfect pass (a short or narrow cut), annotated with the flash that is left. About 60 % are JPEG
with quality 60-95. Image k is drawn from ``default_rng([seed, index])``.
"""

from __future__ import annotations

import os
from dataclasses import replace
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from app.errors import InputError
from app.io_utils import write_json
from calibration.se3 import invert, transform_points
from datasets.synthetic.cameras import mm_per_px_at, wrist_camera, wrist_view_pose
from datasets.synthetic.coco_out import seam_annotation, write_encoded
from datasets.synthetic.fixed_set import check_out_dir
from datasets.synthetic.render import Rendered, render
from datasets.synthetic.scene import FrameScene, Light, sample_scene

NEGATIVE_FRACTION = 0.15
PARTLY_CLEANED_FRACTION = 0.12  # positives seen after an imperfect pass: what is left is the seam
JPEG_FRACTION = 0.6
MIN_MASK_PX = 30  # a seam sliver smaller than this at the image border is not annotated
# how the same scenes may be imaged, to measure what each degradation costs a model
# (bench/segment_quality.py): "as_drawn" the set as it is; "lossless" no JPEG; "sharp" no JPEG
# and the optics' blur fixed at 0.5 px; "ideal" no JPEG, no sensor noise, blur 0.5 px and the
# nominal exposure, white balance, gamma and vignetting
IMAGE_QUALITIES = ("as_drawn", "lossless", "sharp", "ideal")


def _check_quality(quality: str) -> None:
    if quality not in IMAGE_QUALITIES:
        raise InputError(f"quality: expected one of {', '.join(IMAGE_QUALITIES)}, got {quality!r}")


def wrist_sample(
    seed: int,
    index: int,
    *,
    negative: bool | None = None,
    negative_fraction: float = NEGATIVE_FRACTION,
    partly_cleaned_fraction: float = PARTLY_CLEANED_FRACTION,
    quality: str = "as_drawn",
) -> tuple[FrameScene, Rendered, dict[str, Any]]:
    """Scene, rendering and per-image truth of image ``index``. The fractions change how often
    a corner is cleaned (a negative) or seen after an imperfect pass; the random draws are the
    same whatever they are, so the default set stays reproducible. ``quality`` (one of
    ``IMAGE_QUALITIES``) images the same scene and truth more cleanly."""
    _check_quality(quality)
    rng = np.random.default_rng([seed, index])
    if negative is None:
        negative = bool(rng.random() < negative_fraction)
    never_flashed = negative and bool(rng.random() < 0.5)
    scene = sample_scene(rng, clean=never_flashed)
    corner = int(rng.integers(0, 4))
    camera = wrist_camera()
    T = wrist_view_pose(scene, corner, rng, camera=camera)
    if negative and not never_flashed:
        # cleaned: passes along the centerline wide enough to take all of it
        line = scene.corner_truth(corner).seam_centerline_base
        d = scene.corner_truth(corner).seam_direction_base
        ext = np.vstack(
            [line[0] - np.array([*d, 0.0]) * 0.008, line, line[-1] + np.array([*d, 0.0]) * 0.004]
        )
        for off in np.linspace(-0.004, 0.004, 5):
            nrm = np.array([-d[1], d[0], 0.0]) * off
            scene.remove_flash(ext + nrm, 0.0025)
    partly_cleaned = False
    if not negative and rng.random() < partly_cleaned_fraction:
        # after a pass that missed some: a narrow or short cut leaves edges or a stretch of flash
        line = scene.corner_truth(corner).seam_centerline_base
        n_pts = len(line)
        a = int(rng.integers(0, n_pts // 2))
        b = int(rng.integers(a + n_pts // 4, n_pts + 1))
        offset = rng.uniform(-0.001, 0.001, 2)
        scene.remove_flash(line[a:b] + np.array([*offset, 0.0]), float(rng.uniform(0.001, 0.0025)))
        partly_cleaned = True
    lights = list(scene.lights)
    if rng.random() < 0.5:  # a ring light beside the lens
        pos = T[:3, 3] + rng.uniform(-0.05, 0.05, 3)
        lights = [Light(pos, float(rng.uniform(0.5, 1.0))), *lights[: rng.integers(0, 2)]]
    scene_lit = replace(scene, lights=lights)
    rendered = render(
        scene_lit,
        camera,
        T,
        rng=None if quality == "ideal" else rng,
        blur_sigma=0.5 if quality == "sharp" else None,
    )
    mask = rendered.seam_mask == corner + 1
    truth = scene.corner_truth(corner)
    uv = camera.project(transform_points(invert(T), truth.seam_centerline_base))
    w, h = camera.size
    inside = np.all(np.isfinite(uv), axis=1)
    inside &= (uv[:, 0] >= 0) & (uv[:, 0] <= w - 1) & (uv[:, 1] >= 0) & (uv[:, 1] <= h - 1)
    record = {
        "mask": mask,
        "corner_index": corner,
        "negative": bool(negative or mask.sum() < MIN_MASK_PX),
        "never_flashed": never_flashed,
        "partly_cleaned": partly_cleaned,
        "centerline_px": uv[inside].tolist(),
        "mm_per_px": mm_per_px_at(camera, T, scene.profile_height),
        "colour": scene.colour,
        "profile_width_m": scene.profile_width,
        "base_from_camera": T.tolist(),
        "jpeg_quality": int(rng.integers(60, 96)) if rng.random() < JPEG_FRACTION else None,
    }
    if quality != "as_drawn":
        record["jpeg_quality"] = None
    return scene, rendered, record


def write_wrist_set(
    out: str | os.PathLike[str],
    n: int,
    seed: int,
    *,
    progress: bool = True,
    negative_fraction: float = NEGATIVE_FRACTION,
    partly_cleaned_fraction: float = PARTLY_CLEANED_FRACTION,
    quality: str = "as_drawn",
) -> Path:
    """Write ``n`` wrist-camera close-ups and their COCO annotations; returns the
    annotations file's path. Raise the fractions for a hard set: more cleaned corners (knife
    traces, weld lines) and more flash left after an imperfect pass. ``quality``: see
    ``IMAGE_QUALITIES``."""
    from tqdm import tqdm

    if n <= 0:
        raise InputError(f"n: expected a positive count, got {n}")
    _check_quality(quality)
    for name, value in (
        ("negative_fraction", negative_fraction),
        ("partly_cleaned_fraction", partly_cleaned_fraction),
    ):
        if not 0.0 <= value <= 1.0:
            raise InputError(f"{name}: expected a fraction in [0, 1], got {value}")
    root = check_out_dir(out)
    images: list[dict[str, Any]] = []
    annotations: list[dict[str, Any]] = []
    camera = wrist_camera()
    for k in tqdm(range(n), desc="synth wrist", unit="img", disable=not progress):
        _scene, rendered, rec = wrist_sample(
            seed,
            k,
            negative_fraction=negative_fraction,
            partly_cleaned_fraction=partly_cleaned_fraction,
            quality=quality,
        )
        q = rec["jpeg_quality"]
        name = f"{k:06d}.jpg" if q else f"{k:06d}.png"
        params = [cv2.IMWRITE_JPEG_QUALITY, q] if q else [cv2.IMWRITE_PNG_COMPRESSION, 3]
        write_encoded(root / "images" / name, rendered.image, params)
        image_id = k + 1
        images.append(
            {
                "id": image_id,
                "file_name": name,
                "width": camera.width,
                "height": camera.height,
                "mm_per_px": rec["mm_per_px"],
                "corner_index": rec["corner_index"],
                "negative": rec["negative"],
                "partly_cleaned": rec["partly_cleaned"],
                "colour": rec["colour"],
                "profile_width_m": rec["profile_width_m"],
                "base_from_camera": rec["base_from_camera"],
                # the seam's (or, cleaned, the former seam's) true centerline in the image
                "seam_line_px": rec["centerline_px"],
            }
        )
        if rec["negative"]:
            continue
        annotations.append(
            seam_annotation(
                len(annotations) + 1,
                image_id,
                rec["mask"],
                rec["centerline_px"],
                rec["mm_per_px"],
            )
        )
    coco = {
        "info": {
            "description": "seampath synthetic wrist-camera seams",
            "seed": seed,
            "generator": "datasets.synthetic.wrist_set",
            "negative_fraction": negative_fraction,
            "partly_cleaned_fraction": partly_cleaned_fraction,
            "quality": quality,
        },
        "images": images,
        "annotations": annotations,
        "categories": [{"id": 1, "name": "seam", "supercategory": "weld"}],
    }
    from calibration.camera_io import save_camera

    save_camera(root / "camera.yaml", camera)
    return write_json(root / "annotations.json", coco)
