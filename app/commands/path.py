"""seampath path — the ordered centerline of a seam mask.

  seampath path MASK.png [--out FILE]

MASK.png is a binary PNG (0 = background, one non-zero level = seam). Prints one JSON object:
``centerline_px`` [[u, v], ...] ordered end to end (pixel centres at integers), ``length_px``,
``ms`` (time to extract it), ``width_px`` (median strip width), ``touches_border``, ``pieces``
(blobs joined across breaks), ``holes_filled``, ``blobs_ignored`` (each with area, centroid and
why). Exit 2 for a file that is not a binary PNG mask, 3 when no blob is a seam.
"""

from __future__ import annotations

import argparse
from pathlib import Path

_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("mask", type=Path, help="binary seam mask (PNG)")
    parser.add_argument("--out", type=Path, default=None, help="also write the JSON here")


def read_mask(path: Path) -> object:
    """Decode a PNG mask as stored (no colour conversion, any bit depth)."""
    import cv2
    import numpy as np

    from app.errors import InputError

    if not path.is_file():
        raise InputError(f"{path}: mask file not found")
    data = path.read_bytes()
    if not data:
        raise InputError(f"{path}: mask file is empty")
    if not data.startswith(_PNG_SIGNATURE):
        raise InputError(f"{path}: expected a PNG mask, got a file that is not PNG")
    image = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
    if image is None or image.size == 0:
        raise InputError(f"{path}: expected a PNG mask, could not decode it")
    if image.ndim == 3 and image.shape[2] == 4:
        image = image[..., :3]  # alpha is not seam evidence
    return image


def run(args: argparse.Namespace) -> int:
    import cv2

    # One mask is a few thousand pixels: OpenCV's thread pool costs more than it shares out
    # (1.9 ms a mask single-threaded, 3.5 ms with its 2 threads, wrist+alt+synthetic masks).
    # Set before seam_path's import-time warm-up, so that it warms the same set-up.
    cv2.setNumThreads(1)
    from app.io_utils import to_json, write_json
    from app.vision.seam_path import centerline_from_mask

    mask = read_mask(args.mask)
    seam = centerline_from_mask(mask, source=str(args.mask))  # type: ignore[arg-type]
    result = {"mask": str(args.mask), **seam.to_json()}
    if args.out is not None:
        write_json(args.out, result)
    print(to_json(result, indent=None))
    return 0
