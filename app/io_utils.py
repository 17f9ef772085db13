"""Atomic file writes and checked reads: nothing half-written, bad input named exactly."""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from app.errors import InputError


def atomic_write(path: str | os.PathLike[str], write: Callable[[Path], object]) -> Path:
    """Call ``write(tmp_path)`` then rename onto ``path`` so readers never see a partial file.

    The temporary file keeps the target's suffix so writers that pick a format from the
    extension (cv2.imwrite, np.save) still work.
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp_name = tempfile.mkstemp(
        prefix=f".{target.stem}.", suffix=f".tmp{target.suffix}", dir=target.parent
    )
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        write(tmp)
        os.replace(tmp, target)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return target


def _json_default(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def to_json(data: Any, indent: int | None = 2) -> str:
    """JSON text with numpy arrays and scalars converted."""
    return json.dumps(data, indent=indent, default=_json_default, allow_nan=False)


def write_json(path: str | os.PathLike[str], data: Any, indent: int | None = 2) -> Path:
    text = to_json(data, indent=indent)
    return atomic_write(path, lambda tmp: tmp.write_text(text + "\n"))


def write_text(path: str | os.PathLike[str], text: str) -> Path:
    return atomic_write(path, lambda tmp: tmp.write_text(text))


def write_image(path: str | os.PathLike[str], image: np.ndarray) -> Path:
    import cv2

    def _write(tmp: Path) -> None:
        if not cv2.imwrite(str(tmp), image):
            raise OSError(f"{path}: could not encode image")

    return atomic_write(path, _write)


def read_json(path: str | os.PathLike[str]) -> Any:
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{p}: file not found")
    try:
        return json.loads(p.read_text())
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError(f"{p}: expected JSON, could not parse it ({exc})") from None


def read_image(path: str | os.PathLike[str], grayscale: bool = False) -> np.ndarray:
    """Read an image as uint8 BGR (or gray); InputError if missing, unreadable or empty."""
    import cv2

    p = Path(path)
    if not p.is_file():
        raise InputError(f"{p}: image file not found")
    data = np.fromfile(str(p), dtype=np.uint8)
    if data.size == 0:
        raise InputError(f"{p}: image file is empty")
    flag = cv2.IMREAD_GRAYSCALE if grayscale else cv2.IMREAD_COLOR
    image = cv2.imdecode(data, flag)
    if image is None or image.size == 0:
        raise InputError(f"{p}: expected a PNG/JPEG/BMP/TIFF image, could not decode it")
    return image
