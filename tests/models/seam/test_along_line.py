"""SeamSegmenter.along_line: the refiner's look along a known line, split into pieces."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from torch import nn

from app.errors import InputError
from models.seam.build import build_segmenter
from models.seam.infer import SeamSegmenter
from models.seam.refine import RefinerConfig
from tests.models.seam.conftest import TINY_DETECTOR


class TwoPieces(nn.Module):
    """Logits +8 over two stretches of the crop's middle rows, -8 elsewhere."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        b, _, h, w = x.shape
        out = torch.full((b, 1, h, w), -8.0)
        mid = h // 2
        out[:, :, mid - 4 : mid + 4, 10:30] = 8.0  # 40 px long at 2 px a column
        out[:, :, mid - 1 : mid + 1, 60:62] = 8.0  # a speck: 2 x 4 px
        out[:, :, mid - 3 : mid + 3, 120:170] = 8.0
        return out


def _segmenter() -> SeamSegmenter:
    seg = SeamSegmenter(
        build_segmenter(architecture="mobilenet_v3_fpn_cpu", **TINY_DETECTOR),
        None,
        RefinerConfig(),
        {"runtime": "torch"},
    )
    seg.refiner = TwoPieces()  # type: ignore[assignment]
    return seg


def test_pieces_along_the_line_best_first_and_small_ones_dropped() -> None:
    seg = _segmenter()
    image = np.zeros((480, 640, 3), np.uint8)
    dets = seg.along_line(image, (20.0, 240.0), (620.0, 240.0), min_area_px=12)
    assert len(dets) == 2  # the speck (8 px) is below min_area_px
    assert dets[0].score >= dets[1].score
    for d in dets:
        assert 0.5 < d.score <= 1.0
        ys, xs = np.nonzero(d.mask)
        assert abs(ys.mean() - 240) < 1.5  # on the line
        assert d.box == (xs.min(), ys.min(), xs.max() + 1, ys.max() + 1)
    assert not (dets[0].mask & dets[1].mask).any()
    areas = sorted(int(d.mask.sum()) for d in dets)
    assert 250 <= areas[0] <= 400 and 500 <= areas[1] <= 750  # 40 x 8 and 100 x 6 px
    assert len(seg.along_line(image, (20.0, 240.0), (620.0, 240.0), min_area_px=1)) == 3


def test_a_degenerate_line_is_an_input_error() -> None:
    seg = _segmenter()
    image = np.zeros((480, 640, 3), np.uint8)
    with pytest.raises(InputError, match="distinct finite"):
        seg.along_line(image, (100.0, 100.0), (100.2, 100.0))
    with pytest.raises(InputError, match="distinct finite"):
        seg.along_line(image, (np.nan, 100.0), (300.0, 100.0))


def test_without_a_refiner_nothing_is_found() -> None:
    seg = _segmenter()
    seg.refiner = None
    assert seg.along_line(np.zeros((480, 640, 3), np.uint8), (0, 0), (100, 100)) == []
