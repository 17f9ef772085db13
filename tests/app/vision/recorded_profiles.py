"""Median cross-profiles recorded from the corner locator's ``_refine_edge`` (files in
``data_corner_profiles/``), and the step choice on one of them."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from app.vision.corner_locator import _choose_step

DATA = Path(__file__).parent / "data_corner_profiles"


def load_profiles(file_name: str) -> dict[str, Any]:
    return dict(json.loads((DATA / file_name).read_text()))


def choose_on(case: dict[str, Any]) -> tuple[float, bool]:
    """``_choose_step`` on a recorded case: (offset px, matched)."""
    lo, hi, step = case["offsets"]
    offsets = np.arange(lo, hi + 1e-9, step)
    offset, _, matched, _ = _choose_step(
        np.asarray(case["profile"]),
        offsets,
        np.asarray(case["ref"]),
        case["band_px"],
        case["groove_px"],
    )
    return float(offset), bool(matched)
