"""What every wrist-set writer writes the same way: encoded images, atomically, and the COCO
annotation of one seam mask (RLE, area, box, its true centerline and scale)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from app.errors import InputError
from app.io_utils import atomic_write


def set_root(out: str | os.PathLike[str], n: int) -> Path:
    """The output directory of a set of ``n`` images, after checking both (one-line errors)."""
    if n <= 0:
        raise InputError(f"n: expected a positive count, got {n}")
    root = Path(out)
    if root.exists() and not root.is_dir():
        raise InputError(f"{root}: expected an output directory, got an existing file")
    return root


def write_encoded(path: Path, image: np.ndarray, params: list[int]) -> None:
    """Encode ``image`` by ``path``'s suffix with OpenCV ``params`` and write it atomically."""
    ok, buf = cv2.imencode(path.suffix, image, params)
    if not ok:
        raise OSError(f"{path}: could not encode image")
    atomic_write(path, lambda tmp: tmp.write_bytes(buf.tobytes()))


def seam_annotation(
    ann_id: int,
    image_id: int,
    mask: np.ndarray,
    centerline_px: list[list[float]],
    mm_per_px: float,
) -> dict[str, Any]:
    """The COCO annotation (category 1, ``seam``) of a bool mask, as RLE with its area and box."""
    from pycocotools import mask as mask_utils

    enc = mask_utils.encode(np.asfortranarray(mask.astype(np.uint8)))
    return {
        "id": ann_id,
        "image_id": image_id,
        "category_id": 1,
        "segmentation": {
            "size": [int(v) for v in enc["size"]],
            "counts": enc["counts"].decode("ascii"),
        },
        "area": float(mask_utils.area(enc)),
        "bbox": [float(v) for v in mask_utils.toBbox(enc)],
        "iscrowd": 0,
        "centerline_px": centerline_px,
        "mm_per_px": mm_per_px,
    }
