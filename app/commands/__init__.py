"""The seampath commands, one module each (see app/cli.py); what several of them share."""

from __future__ import annotations

import argparse


def add_inference_threads(parser: argparse.ArgumentParser) -> None:
    """``--threads`` for the commands that run the seam model (detect, evaluate)."""
    parser.add_argument(
        "--threads",
        type=int,
        default=2,
        help=(
            "cores for the model: ONNX Runtime's threads, torch keeps one (SeamSegmenter."
            "use_threads); 2 on this 2-core machine: 102-107 ms an image, 1: 117-147 ms"
        ),
    )
