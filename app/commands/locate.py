"""Find the window frame's outer corner in a fixed-camera image.

  seampath locate IMAGE --camera CAMERA.yaml --plane-z Z [--out FILE] [--overlay PNG]

Prints one JSON object: ``corner_px`` [u, v] in the original (distorted) image,
``corner_base_m`` [x, y, z] (the outer vertex of the frame's top face on the plane
z = Z), ``seam_direction_base`` [dx, dy] (unit, from the corner into the frame) and
``confidence`` in [0, 1]. ``--out`` also writes it to FILE; ``--overlay`` writes the image with
the found edges, seam and corner drawn. Exit 2 on bad input (one line on stderr), exit 3 with
``{"error": ...}`` on stdout when no corner is found with confidence.
"""

from __future__ import annotations

import argparse
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("image", type=Path, help="fixed-camera image (PNG/JPEG/BMP/TIFF)")
    parser.add_argument(
        "--camera", type=Path, required=True, help="camera file with base_from_camera"
    )
    parser.add_argument(
        "--plane-z",
        type=float,
        required=True,
        help="height of the profile's top face above the table, metres",
    )
    parser.add_argument("--out", type=Path, help="also write the JSON result here")
    parser.add_argument("--overlay", type=Path, help="write the image with the result drawn")


def run(args: argparse.Namespace) -> int:
    import math

    from app.errors import InputError
    from app.io_utils import read_image, to_json, write_image, write_text
    from app.vision.corner_locator import draw_corner, locate_corner
    from calibration.camera_io import load_camera

    if not math.isfinite(args.plane_z):
        raise InputError(f"--plane-z: expected a finite height in metres, got {args.plane_z}")
    camera = load_camera(args.camera)
    if camera.base_from_camera is None:
        raise InputError(
            f"{args.camera}: base_from_camera: expected the fixed camera's mount transform, "
            "got none"
        )
    image = read_image(args.image)
    h, w = image.shape[:2]
    if (w, h) != (camera.width, camera.height):
        raise InputError(
            f"{args.image}: expected {camera.width}x{camera.height} pixels "
            f"(image_width/image_height of {args.camera}), got {w}x{h}"
        )
    result = locate_corner(image, camera, args.plane_z)
    text = to_json(result.to_json(), indent=None)
    print(text)
    if args.out is not None:
        write_text(args.out, text + "\n")
    if args.overlay is not None:
        write_image(args.overlay, draw_corner(image, result))
    return 0
