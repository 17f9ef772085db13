"""The refiner's loss: Dice over the batch or per crop, and BCE weighted at the seam's edges."""

from __future__ import annotations

import pytest
import torch

from models.seam.refine import MAX_HARD_WEIGHT, MIN_DICE_PX, refiner_loss
from models.seam.train import TrainConfig


def _strips(widths: list[int], h: int = 48, w: int = 64) -> torch.Tensor:
    t = torch.zeros(len(widths), 1, h, w)
    for i, width in enumerate(widths):
        top = (h - width) // 2
        t[i, 0, top : top + width] = 1.0
    return t


def _logits(prob: torch.Tensor) -> torch.Tensor:
    return torch.logit(prob.clamp(1e-4, 1 - 1e-4))


def test_per_crop_dice_weighs_a_narrow_seams_miss_as_its_own_iou() -> None:
    target = _strips([30, 4])
    pred = target.clone()
    pred[1, 0, :, 32:] = 0.0  # the narrow seam found over half its length only
    logits = _logits(pred)
    batch = refiner_loss(logits, target, dice="batch", dice_weight=1.0)
    crop = refiner_loss(logits, target, dice="crop", dice_weight=1.0)
    # the narrow crop alone: Dice 1 - 2 * 128 / (128 + 256) = 1/3, averaged with a perfect crop
    assert float(crop - batch) > 0.1
    pred[1] = target[1]
    assert float(refiner_loss(_logits(pred), target, dice="crop", dice_weight=1.0)) < 1e-2


def test_crops_with_too_little_seam_get_no_dice_of_their_own() -> None:
    target = _strips([10, 10])
    target[1] = 0.0
    target[1, 0, 20, : int(MIN_DICE_PX) - 1] = 1.0  # a tip just under the minimum
    pred = target.clone()
    pred[1] = 0.0  # the tip missed: BCE sees it, the per-crop Dice does not
    with_tip = refiner_loss(_logits(pred), target, dice="crop", dice_weight=1.0)
    bce_only = refiner_loss(_logits(pred), target, dice="crop", dice_weight=0.0)
    assert float(with_tip - bce_only) < 1e-3
    # no crop with enough seam at all: a finite loss, Dice zero
    empty = torch.zeros_like(target)
    assert torch.isfinite(refiner_loss(_logits(pred), empty, dice="crop"))


def test_edge_weight_makes_an_edge_error_cost_more_than_one_inside() -> None:
    target = _strips([12])
    at_edge, inside = target.clone(), target.clone()
    top = (48 - 12) // 2
    at_edge[0, 0, top - 1] = 1.0  # one row too wide at the edge
    inside[0, 0, 0] = 1.0  # the same number of wrong pixels far from the seam

    def cost(pred: torch.Tensor, weight: float) -> float:
        return float(refiner_loss(_logits(pred), target, edge_weight=weight, dice_weight=0.0))

    assert cost(at_edge, 0.0) == pytest.approx(cost(inside, 0.0), rel=1e-4)
    assert cost(at_edge, 2.0) > 1.5 * cost(inside, 2.0)


def test_unknown_dice_mode_is_refused() -> None:
    t = _strips([8])
    with pytest.raises(ValueError, match="dice"):
        refiner_loss(_logits(t), t, dice="pixel")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="refiner_dice"):
        TrainConfig(refiner_dice="pixel")


def _crop_grads(pred: torch.Tensor, target: torch.Tensor, hard_weight: float) -> torch.Tensor:
    logits = _logits(pred).requires_grad_(True)
    refiner_loss(
        logits, target, dice="crop", edge_weight=1.0, dice_weight=1.0, hard_weight=hard_weight
    ).backward()
    assert logits.grad is not None
    return logits.grad.abs().sum(dim=(1, 2, 3))


def test_hard_weight_moves_the_gradient_to_the_crop_that_is_wrong() -> None:
    target = _strips([10, 10, 10, 10])
    pred = target.clone() * 0.9 + 0.05
    pred[3, 0, 19:21] = 0.1  # one crop reads its edge rows a pixel out
    plain = _crop_grads(pred, target, 0.0)
    hard = _crop_grads(pred, target, 1.0)
    assert hard[3] / hard[0] > 1.5 * (plain[3] / plain[0])


def test_hard_weight_on_equal_crops_is_the_mean_crop_loss() -> None:
    target = _strips([8, 8, 8])
    logits = _logits(target * 0.8 + 0.1)
    one = refiner_loss(
        logits[:1], target[:1], dice="crop", edge_weight=1.0, dice_weight=1.0, hard_weight=2.0
    )
    three = refiner_loss(
        logits, target, dice="crop", edge_weight=1.0, dice_weight=1.0, hard_weight=2.0
    )
    assert torch.allclose(one, three, atol=1e-6)
    # equal crops weigh 1 each: the unweighted per-crop loss
    plain = refiner_loss(logits, target, dice="crop", edge_weight=1.0, dice_weight=1.0)
    assert torch.allclose(three, plain, atol=1e-6)
    assert torch.allclose(
        three,
        refiner_loss(
            logits, target, dice="crop", edge_weight=1.0, dice_weight=1.0, hard_weight=1.0
        ),
    )


def test_no_crop_weighs_more_than_the_cap() -> None:
    target = _strips([10] * 8)
    pred = target * 0.98 + 0.01
    pred[0] = 1 - pred[0]  # one crop entirely wrong: alone it would take the batch
    per = [
        float(
            refiner_loss(
                _logits(pred[i : i + 1]),
                target[i : i + 1],
                dice="crop",
                edge_weight=1.0,
                dice_weight=1.0,
            )
        )
        for i in range(8)
    ]
    hard = float(
        refiner_loss(
            _logits(pred), target, dice="crop", edge_weight=1.0, dice_weight=1.0, hard_weight=3.0
        )
    )
    assert hard == pytest.approx(MAX_HARD_WEIGHT * per[0] / 8, rel=0.05)


def test_hard_weight_needs_a_loss_per_crop() -> None:
    t = _strips([8])
    with pytest.raises(ValueError, match="per crop"):
        refiner_loss(_logits(t), t, dice="batch", hard_weight=1.0)
    with pytest.raises(ValueError, match="refiner_dice: crop"):
        TrainConfig(refiner_hard_weight=1.0)
    assert TrainConfig(refiner_hard_weight=1.0, refiner_dice="crop").refiner_hard_weight == 1.0
