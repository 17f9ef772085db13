"""The seampath commands, one module each (see app/cli.py); what several of them share."""

from __future__ import annotations

import argparse


def add_inference_threads(parser: argparse.ArgumentParser) -> None:
    """``--threads`` for the commands that run the seam model (detect, evaluate)."""
    parser.add_argument(
        "--threads",
        type=int,
        default=1,
        help=(
            "torch and ONNX Runtime threads (1: on this 2-core machine, quiet, one thread ran "
            "129-137 ms an image and two 172-211 ms; seampath evaluate, 60 test images)"
        ),
    )
