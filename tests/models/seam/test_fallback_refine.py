"""SeamSegmenter.predict's fallback: the next rough detections are refined only while no refined
one is confident."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

import models.seam.infer as infer
from app.errors import InputError
from models.seam.build import build_segmenter
from models.seam.infer import SeamSegmenter
from models.seam.refine import RefinerConfig, RefinerNet
from tests.models.seam.conftest import TINY_DETECTOR

H, W = 480, 640


def _strip(y: int) -> np.ndarray:
    m = np.zeros((H, W), bool)
    m[y - 5 : y + 6, 20:620] = True  # a 600 x 11 px seam: full length, refined score = mean prob
    return m


def _segmenter(fallback: int, *, refiner: bool = True) -> SeamSegmenter:
    return SeamSegmenter(
        build_segmenter(architecture="mobilenet_v3_fpn_cpu", **TINY_DETECTOR),
        RefinerNet(4) if refiner else None,
        RefinerConfig(),
        {"runtime": "torch", "score_threshold": 0.6, "fallback_refine": fallback},
    )


@pytest.fixture
def staged(monkeypatch: pytest.MonkeyPatch) -> dict[str, Any]:
    """Three rough detections (rows 100, 240, 380, best first); the refiner's answer for each
    row is set per test: None (no seam there) or a mean probability."""
    state: dict[str, Any] = {"answers": {}, "refined": []}

    def rough(self: SeamSegmenter, image: np.ndarray) -> list[Any]:
        out = [
            (_strip(y), 0.9 - 0.1 * k, (20.0, y - 5.0, 620.0, y + 5.0))
            for k, y in enumerate((100, 240, 380))
        ]
        return out[: self._rough_limit()]

    def refine_mask(
        net: Any, image: np.ndarray, rough_mask: np.ndarray, cfg: Any, **kw: Any
    ) -> Any:
        y = int(np.nonzero(rough_mask)[0].mean())
        state["refined"].append(y)
        prob = state["answers"].get(y)
        if prob is None:
            return np.zeros((H, W), bool), 0.0
        return _strip(y), float(prob)

    monkeypatch.setattr(SeamSegmenter, "rough", rough)
    monkeypatch.setattr(infer, "refine_mask", refine_mask)
    return state


IMAGE = np.zeros((H, W, 3), np.uint8)


def test_a_seam_behind_a_false_first_box_is_found(staged: dict[str, Any]) -> None:
    staged["answers"] = {240: 0.9}  # the best box is a false line, the second holds the seam
    assert _segmenter(0).predict(IMAGE) == []
    assert staged["refined"] == [100]
    staged["refined"].clear()
    dets = _segmenter(2).predict(IMAGE)
    assert [int(np.nonzero(d.mask)[0].mean()) for d in dets] == [240]
    assert dets[0].score == pytest.approx(0.9)
    assert staged["refined"] == [100, 240]  # stopped at the confident one: 380 never refined


def test_no_fallback_once_the_first_is_confident(staged: dict[str, Any]) -> None:
    staged["answers"] = {100: 0.8, 240: 0.95}
    dets = _segmenter(2).predict(IMAGE)
    assert staged["refined"] == [100]
    assert len(dets) == 1 and dets[0].score == pytest.approx(0.8)


def test_an_unconfident_first_is_kept_beside_the_fallbacks(staged: dict[str, Any]) -> None:
    staged["answers"] = {100: 0.5, 380: 0.55}  # nothing reaches 0.6: every candidate is tried
    dets = _segmenter(2).predict(IMAGE)
    assert staged["refined"] == [100, 240, 380]
    assert [round(d.score, 2) for d in dets] == [0.55, 0.5]  # best refined score first


def test_rough_limit_counts_fallbacks_only_when_refining() -> None:
    assert _segmenter(2)._rough_limit() == 3
    assert _segmenter(0)._rough_limit() == 1
    assert _segmenter(2, refiner=False)._rough_limit() == 1
    seg = _segmenter(2)
    seg.inference["refine"] = False
    assert seg._rough_limit() == 1


@pytest.mark.parametrize("bad", [-1, 1.5, "2", True, None])
def test_a_bad_fallback_count_fails_at_load(bad: Any) -> None:
    with pytest.raises(InputError, match=r"inference\.fallback_refine"):
        _segmenter(bad)
