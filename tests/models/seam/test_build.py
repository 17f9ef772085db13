"""Builder: shapes, empty targets, a seeded golden loss, bad architecture names."""

from __future__ import annotations

import pytest
import torch

from app.errors import InputError
from models.seam.build import build_segmenter, count_parameters
from tests.models.seam.conftest import TINY_DETECTOR


def _batch() -> tuple[list[torch.Tensor], list[dict[str, torch.Tensor]]]:
    g = torch.Generator().manual_seed(0)
    images = [torch.rand(3, 120, 160, generator=g) for _ in range(2)]
    mask = torch.zeros(1, 120, 160, dtype=torch.uint8)
    mask[0, 50:60, 10:150] = 1
    targets = [
        {
            "boxes": torch.tensor([[10.0, 50.0, 150.0, 60.0]]),
            "labels": torch.tensor([1]),
            "masks": mask,
        },
        {
            "boxes": torch.zeros(0, 4),
            "labels": torch.zeros(0, dtype=torch.int64),
            "masks": torch.zeros(0, 120, 160, dtype=torch.uint8),
        },
    ]
    return images, targets


def test_cpu_architecture_shapes_and_size() -> None:
    torch.manual_seed(0)
    model = build_segmenter(**TINY_DETECTOR).eval()
    assert count_parameters(model) < 6.5e6  # fp16 shipping file stays far below 25 MB
    with torch.no_grad():
        out = model([torch.rand(3, 120, 160)])[0]
    n = len(out["boxes"])
    assert out["boxes"].shape == (n, 4)
    assert out["scores"].shape == (n,)
    assert out["masks"].shape == (n, 1, 120, 160)


def test_training_losses_and_empty_target_gives_zero_mask_loss() -> None:
    torch.manual_seed(0)
    model = build_segmenter(**TINY_DETECTOR).train()
    images, targets = _batch()
    losses = model(images[1:], targets[1:])  # the negative image alone
    assert set(losses) == {
        "loss_classifier",
        "loss_box_reg",
        "loss_mask",
        "loss_objectness",
        "loss_rpn_box_reg",
    }
    assert losses["loss_mask"].item() == 0.0
    assert losses["loss_box_reg"].item() == 0.0
    assert losses["loss_classifier"].item() > 0.0


def test_seeded_golden_loss() -> None:
    """Pins the forward logic: the same seed and batch give the same losses."""
    torch.manual_seed(1234)
    model = build_segmenter(**TINY_DETECTOR).train()
    images, targets = _batch()
    torch.manual_seed(99)  # RoI / anchor sampling
    losses = {k: round(v.item(), 4) for k, v in model(images, targets).items()}
    assert losses == pytest.approx(GOLDEN, abs=2e-3)


# Measured with torch 2.14.1 / torchvision 0.29.1 on CPU; a change here means the builder's
# layers, initialisation or sampling changed.
GOLDEN = {
    "loss_classifier": 0.8275,
    "loss_box_reg": 0.0017,
    "loss_mask": 0.8616,
    "loss_objectness": 0.6922,
    "loss_rpn_box_reg": 0.0124,
}


def test_unknown_architecture_is_input_error() -> None:
    with pytest.raises(InputError, match="architecture"):
        build_segmenter(architecture="yolo")
    with pytest.raises(InputError, match="fpn_channels"):
        build_segmenter(architecture="resnet50_fpn_v2", fpn_channels=64)
