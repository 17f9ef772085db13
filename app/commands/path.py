"""seampath path — being built (see the issue for this room)."""

from __future__ import annotations

import argparse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("rest", nargs=argparse.REMAINDER)


def run(args: argparse.Namespace) -> int:
    from app.errors import InputError

    raise InputError("'path' is not available in this build yet")
