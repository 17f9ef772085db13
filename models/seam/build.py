"""Seam segmenter builders: torchvision Mask R-CNN with named architectures.

Two architectures:

* ``mobilenet_v3_fpn_cpu`` (the default): MobileNetV3-Large with trainable BatchNorm (it is
  trained from scratch, so frozen ImageNet statistics would be meaningless), a 128-channel FPN on
  strides 8/16/32 (+ max-pool level), anchors for long thin boxes (aspect 1:8 … 8:1), a 256-wide
  box head, a two-conv 96-channel GroupNorm mask head (its mask only has to show the seam's
  direction) and few proposals/RoIs. It runs on images already
  scaled to ``detector_max_side`` (256 px for the 640x480 wrist camera): at that size the detector
  only has to find the seam and its rough mask; the full-resolution precision comes from the
  refiner (models/seam/refine.py).
* ``resnet50_fpn_v2``: torchvision's reference ``maskrcnn_resnet50_fpn_v2`` (for a GPU).

``build_segmenter`` is keyword-only; anything not given gets the architecture's default, and any
``MaskRCNN`` keyword may be overridden.
"""

from __future__ import annotations

import os
from typing import Any

import torch
from torch import nn
from torchvision.models import mobilenet
from torchvision.models.detection import MaskRCNN, maskrcnn_resnet50_fpn_v2
from torchvision.models.detection.anchor_utils import AnchorGenerator
from torchvision.models.detection.backbone_utils import BackboneWithFPN
from torchvision.models.detection.faster_rcnn import FastRCNNPredictor, TwoMLPHead
from torchvision.models.detection.mask_rcnn import MaskRCNNHeads, MaskRCNNPredictor
from torchvision.ops import MultiScaleRoIAlign
from torchvision.ops.feature_pyramid_network import LastLevelMaxPool

from app.errors import InputError

ARCHITECTURES = ("mobilenet_v3_fpn_cpu", "resnet50_fpn_v2")

# Defaults of the CPU architecture; every key may be overridden through build_segmenter(**kw).
CPU_DEFAULTS: dict[str, Any] = {
    "fpn_channels": 128,
    "box_head_width": 256,
    "mask_head_layers": [96, 96],
    # One anchor size pair per FPN level (strides 8, 16, 32, 64), in detector-input pixels.
    "anchor_sizes": [[16, 32], [48, 80], [112, 160], [224, 320]],
    # h/w ratios: a straight seam lying along an image axis has a box of 1:10 or worse.
    "aspect_ratios": [0.125, 0.25, 0.5, 1.0, 2.0, 4.0, 8.0],
    # The detector sees images whose longer side is 256 px (infer.detector_input scales them;
    # 0.4 x for the 640x480 wrist camera, seams 3-10 px wide there); min/max_size keep
    # torchvision's own transform a no-op at that size.
    "min_size": 192,
    "max_size": 256,
    "rpn_pre_nms_top_n_train": 600,
    "rpn_post_nms_top_n_train": 300,
    "rpn_pre_nms_top_n_test": 300,
    "rpn_post_nms_top_n_test": 100,
    "rpn_batch_size_per_image": 128,
    "box_batch_size_per_image": 64,
    "box_detections_per_img": 10,
    "box_score_thresh": 0.05,
}
_CPU_ONLY_KEYS = (
    "fpn_channels",
    "box_head_width",
    "mask_head_layers",
    "anchor_sizes",
    "aspect_ratios",
)


def _mobilenet_fpn_backbone(fpn_channels: int) -> BackboneWithFPN:
    """MobileNetV3-Large features with an FPN on the last three strided stages (8, 16, 32)."""
    net = mobilenet.mobilenet_v3_large(weights=None, norm_layer=nn.BatchNorm2d)
    features = net.features
    # Same stage bookkeeping as torchvision's _mobilenet_extractor, which hard-codes 256 channels.
    stage_indices = (
        [0]
        + [i for i, b in enumerate(features) if getattr(b, "_is_cn", False)]
        + [len(features) - 1]
    )
    returned = [len(stage_indices) - 3, len(stage_indices) - 2, len(stage_indices) - 1]
    return_layers = {f"{stage_indices[k]}": str(v) for v, k in enumerate(returned)}
    in_channels = [features[stage_indices[i]].out_channels for i in returned]
    return BackboneWithFPN(
        features, return_layers, in_channels, fpn_channels, extra_blocks=LastLevelMaxPool()
    )


def _group_norm(channels: int) -> nn.GroupNorm:
    return nn.GroupNorm(min(16, channels), channels)


def _build_cpu(num_classes: int, options: dict[str, Any]) -> MaskRCNN:
    opts = {**CPU_DEFAULTS, **options}
    channels = int(opts.pop("fpn_channels"))
    width = int(opts.pop("box_head_width"))
    mask_layers = [int(c) for c in opts.pop("mask_head_layers")]
    sizes = tuple(tuple(int(s) for s in level) for level in opts.pop("anchor_sizes"))
    ratios = tuple(float(r) for r in opts.pop("aspect_ratios"))
    backbone = _mobilenet_fpn_backbone(channels)
    anchors = AnchorGenerator(sizes=sizes, aspect_ratios=(ratios,) * len(sizes))
    if len(sizes) != 4:
        raise InputError(f"anchor_sizes: expected 4 levels (strides 8-64), got {len(sizes)}")
    box_pool = MultiScaleRoIAlign(featmap_names=["0", "1", "2"], output_size=7, sampling_ratio=2)
    mask_pool = MultiScaleRoIAlign(featmap_names=["0", "1", "2"], output_size=14, sampling_ratio=2)
    return MaskRCNN(
        backbone,
        num_classes=None,
        rpn_anchor_generator=anchors,
        box_roi_pool=box_pool,
        box_head=TwoMLPHead(channels * 7 * 7, width),
        box_predictor=FastRCNNPredictor(width, num_classes),
        mask_roi_pool=mask_pool,
        # GroupNorm: without it the from-scratch mask logits start at +-10 (mask loss ~6).
        mask_head=MaskRCNNHeads(channels, mask_layers, 1, norm_layer=_group_norm),
        mask_predictor=MaskRCNNPredictor(mask_layers[-1], mask_layers[-1], num_classes),
        **opts,
    )


def build_segmenter(
    *,
    architecture: str = "mobilenet_v3_fpn_cpu",
    num_classes: int = 2,
    weights_path: str | os.PathLike[str] | None = None,
    **overrides: Any,
) -> MaskRCNN:
    """A Mask R-CNN for seams, untrained (random init) or with weights from a local file.

    Args:
        architecture: one of ``ARCHITECTURES``.
        num_classes: including background (2 = background + seam).
        weights_path: a seampath checkpoint (``models/weights/seam.pt`` or a training
            checkpoint) or a plain state dict; its architecture must match.
        overrides: ``MaskRCNN`` keywords or, for the CPU architecture, ``CPU_DEFAULTS`` keys.

    Returns:
        ``MaskRCNN`` taking ``list[FloatTensor[3, H, W]]`` in [0, 1] and, in training, targets
        with ``boxes`` (FloatTensor[N, 4], x1 y1 x2 y2), ``labels`` (Int64Tensor[N]) and
        ``masks`` (UInt8Tensor[N, H, W]).
    """
    if architecture not in ARCHITECTURES:
        raise InputError(
            f"architecture: expected one of {list(ARCHITECTURES)}, got {architecture!r}"
        )
    if num_classes < 2:
        raise InputError(f"num_classes: expected >= 2 (background + seam), got {num_classes}")
    if architecture == "mobilenet_v3_fpn_cpu":
        model = _build_cpu(num_classes, overrides)
    else:
        bad = [k for k in overrides if k in _CPU_ONLY_KEYS]
        if bad:
            raise InputError(f"{bad[0]}: only for mobilenet_v3_fpn_cpu, not {architecture}")
        model = maskrcnn_resnet50_fpn_v2(
            weights=None, weights_backbone=None, num_classes=num_classes, **overrides
        )
    if weights_path is not None:
        from models.seam.checkpoint import load_checkpoint, load_state_checked

        ckpt = load_checkpoint(weights_path, architecture=architecture)
        load_state_checked(model, ckpt["model"], weights_path, "model")
    return model


def count_parameters(model: nn.Module) -> int:
    return sum(p.numel() for p in model.parameters())


def set_backbone_trainable(model: MaskRCNN, trainable: bool) -> None:
    """Freeze (or unfreeze) the backbone body for fine-tuning on few images.

    Frozen BatchNorm layers are also put in eval mode by ``train_mode`` below so their running
    statistics, learnt on thousands of crops, are not overwritten by a 40-image set.
    """
    for p in model.backbone.body.parameters():
        p.requires_grad_(trainable)


def train_mode(model: MaskRCNN, *, backbone_frozen: bool) -> None:
    model.train()
    if backbone_frozen:
        for m in model.backbone.body.modules():
            if isinstance(m, nn.modules.batchnorm._BatchNorm):
                m.eval()


def to_device(model: nn.Module, device: str | torch.device) -> nn.Module:
    return model.to(torch.device(device))
