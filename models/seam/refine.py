"""Full-resolution mask refinement on orientation-normalised crops.

Why: a seam is a 7-24 px wide strip lying at any angle across a 640x480 image. Mask R-CNN's
28x28 mask over the strip's (often nearly square) box has cells wider than the strip, so it cannot
reach IoU 0.9 however well it is trained. The refiner takes the detector's rough mask, finds the
seam's axis (PCA of the mask pixels), samples a rotated crop in which the seam runs
horizontally — 1 image pixel per crop row across the seam (full resolution where precision
matters), ``along_step`` pixels per column along it — runs a small U-Net on it, and warps the
probability map back into the image with bilinear interpolation, so the boundary keeps
sub-pixel precision.

Crop coordinates: column u runs along the axis, row v across it; image point
``p = c + (u - (W-1)/2) * along_step * d + (v - (H-1)/2) * across_step * n`` with ``d`` the unit
axis and ``n = (-d_y, d_x)``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Literal

import cv2
import numpy as np
import torch
import torch.nn.functional as F  # noqa: N812 (the PyTorch convention)
from torch import nn


@dataclass(frozen=True)
class RefinerConfig:
    base_channels: int = 16
    crop_height: int = 96  # samples across the seam (at across_step px each)
    along_step: float = 2.0  # image px per crop column along the seam
    margin_px: float = 48.0  # extra length beyond the rough mask's ends
    train_length: int = 128  # crop columns per training sample
    # the refined probability at which a pixel is seam (inference only). 0.45, not 0.5: the
    # last pass averages two zoomed maps, and the strips it is least sure of (the narrow ones,
    # an unfamiliar renderer's) sit just under 0.5 along their edges and middles. Measured with
    # the stage-9 refiner, AP50 / AP90 at 0.5 -> 0.45: fresh 200 (seed 9090) 0.990 / 0.746 ->
    # 0.990 / 0.785, test 303 0.960 / 0.731 -> 0.960 / 0.756, the alt renderer's 31 and 41 AP90
    # 0.932 -> 0.952 and 0.896 -> 0.915, tuning 404 unchanged, the held-out renderer AP50 0.845
    # -> 0.869; 0.42 lost AP90 again (fresh 0.758, tuning 404 0.709)
    threshold: float = 0.45
    # each crop row's mean and max along the crop's length, mixed and added back to every
    # column at the two coarsest levels (``StripContext``): what the rest of the strip looks
    # like, for the stretches of a faint seam the U-Net's 40-80 px window cannot decide alone.
    # Stage 10 (40 min from stage 9 with it), AP50 / AP90 stage 9 -> 10: held-out renderer
    # 0.869 / 0.620 -> 0.868 / 0.647 (the same 10 seams still lost), tuning 404 AP90 0.760 ->
    # 0.807, alt 41 0.915 -> 0.932, fresh 200 (seed 9090) AP50 0.990 -> 1.000, 0 of 33
    # negatives flagged (1); +2 ms an image
    strip_context: bool = False
    # a residual block at full resolution after the last decoder level (``FullResBlock``):
    # where the strip's edges are placed. Why: after stage 11 the refiner's loss on unseen
    # images equals its loss on its training images (0.147 fresh 9090 vs 0.161 train, the
    # same crops without augmentation), so it underfits, and its masks regress to a typical
    # width: strips under 10 px come out 0.35 px too wide on average, those from 14 px 0.13 px
    # too narrow (fresh 9090), while the full-resolution path had two convolutions. Stage 12
    # (50 min from stage 11 with it; the same last-pass scales), that loss 0.147 -> 0.144
    # (train 0.161 -> 0.158), AP90 on 300 fresh images (seeds 5151, 5252) 0.789 / 0.732 ->
    # 0.814 / 0.730, fresh 200 (seed 9090) 0.786 -> 0.822
    full_res_block: bool = False
    # each crop row's mean and max over a window along it (``LocalStripContext``, 40-80 image
    # px), added after the row context at the same two levels. Why: the row context sums up
    # the whole crop, so where a pass cut part of the seam away the rest of the strip tells
    # the cut stretch it is seam: on partly cleaned seams (fresh 200 + 300 more, stage 12)
    # 43 % of the wrong pixels lie more than 1.5 px from the truth's edge (knife traces called
    # seam, slivers beside them missed), against 12 % on whole seams. Stage 13 (52 min from
    # stage 12 with it and two sets rich in partly cleaned corners), AP90 stage 12 -> 13 on
    # 500 fresh images (seeds 9090, 5151, 5252) 0.842 / 0.836 / 0.740 -> 0.842 / 0.835 /
    # 0.798 (partly cleaned 0.30 / 0.22 / 0.29 -> 0.32 / 0.22 / 0.42), held-out renderer
    # zero-shot AP50 0.930 -> 0.959
    local_context: bool = False
    # a second full-resolution block after the first, its first convolution dilated 2
    # (``FullResBlock(dilation=2)``): a 7 x 7 window where the first block's is 5 x 5. Why:
    # the stage-13 refiner underfits (AP90 0.770 on 100 of its own training images, 0.80-0.84
    # on fresh ones), more training of it traded whole seams for partly cleaned ones, and the
    # seams still lost are decided at full resolution: narrow strips (under 10 px) 0.3 px too
    # wide or too narrow, the 2-4 px slivers beside a knife trace as wide as the seam. Stage 15
    # (55 min from stage 13 with it; not shipped), AP90 on 500 fresh images (seeds 9090, 5151,
    # 5252) 0.842 / 0.835 / 0.798 -> 0.841 / 0.820 / 0.763 (configs/train_seam_refiner_wide.yaml)
    wide_full_res_block: bool = False

    def to_dict(self) -> dict[str, float | int]:
        return dict(self.__dict__)


def _block(cin: int, cout: int) -> nn.Sequential:
    return nn.Sequential(
        nn.Conv2d(cin, cout, 3, padding=1, bias=False),
        nn.BatchNorm2d(cout),
        nn.ReLU(inplace=True),
        nn.Conv2d(cout, cout, 3, padding=1, bias=False),
        nn.BatchNorm2d(cout),
        nn.ReLU(inplace=True),
    )


def _row_mix(channels: int) -> nn.Sequential:
    """A row summary (mean and max: 2 x ``channels``) mixed across neighbouring rows back to
    ``channels``; its last conv starts at zero, so a net grown with it computes what it did."""
    mix = nn.Sequential(
        nn.Conv2d(2 * channels, channels, (3, 1), padding=(1, 0)),
        nn.ReLU(inplace=True),
        nn.Conv2d(channels, channels, 1),
    )
    nn.init.zeros_(mix[-1].weight)
    nn.init.zeros_(mix[-1].bias)
    return mix


class StripContext(nn.Module):
    """Adds to each feature what its crop row holds along the whole crop: the row's mean and
    max over the columns, mixed across neighbouring rows, broadcast back along the row.

    Why: the crop lays the seam along its rows, and the U-Net decides each stretch from a
    window 40-80 image px long; on an unfamiliar look (a flat strip the colour of the foil)
    it called some stretches seam and the rest not (the held-out renderer's misses, 20-46 %
    of the seam above threshold). A row's summary lets the confident stretches inform the
    rest (what it measured: ``RefinerConfig.strip_context``). The last conv starts at zero, so
    a refiner grown with it computes what it did."""

    def __init__(self, channels: int) -> None:
        super().__init__()
        self.mix = _row_mix(channels)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        row = torch.cat([x.mean(dim=3, keepdim=True), x.amax(dim=3, keepdim=True)], 1)
        return x + self.mix(row)


class LocalStripContext(nn.Module):
    """``StripContext`` over a window of ``window`` columns instead of the whole row: what the
    strip looks like nearby, so a stretch that differs from the rest (cut away, broken) can say
    so (what it measured: ``RefinerConfig.local_context``). The last conv starts at zero, so a
    refiner grown with it computes what it did."""

    def __init__(self, channels: int, window: int) -> None:
        super().__init__()
        if window < 3 or window % 2 == 0:
            raise ValueError(f"LocalStripContext window: expected an odd number >= 3, got {window}")
        self.window = window
        self.mix = _row_mix(channels)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        k, pad = (1, self.window), (0, self.window // 2)
        mean = F.avg_pool2d(x, k, stride=1, padding=pad, count_include_pad=False)
        peak = F.max_pool2d(x, k, stride=1, padding=pad)
        return x + self.mix(torch.cat([mean, peak], 1))


# LocalStripContext windows (columns) at the bottleneck (8 crop columns each) and the first
# decoder level (4 each): 40 and 36 crop columns, 80 and 72 image px at scale 1 (the middle
# passes), 42-64 image px at the last pass's scales (0.8-0.58)
LOCAL_WINDOWS = (5, 9)


class FullResBlock(nn.Module):
    """A residual block over the last decoder level and the stem's features, at full
    resolution: two 3x3 convolutions more where the strip's edges are decided (what it
    measured: ``RefinerConfig.full_res_block``). ``dilation`` 2 spreads the first conv's taps
    (``RefinerConfig.wide_full_res_block``). The last conv starts at zero, so a refiner grown
    with it computes what it did."""

    def __init__(self, channels: int, dilation: int = 1) -> None:
        super().__init__()
        self.body = nn.Sequential(
            nn.Conv2d(2 * channels, channels, 3, padding=dilation, dilation=dilation, bias=False),
            nn.BatchNorm2d(channels),
            nn.ReLU(inplace=True),
            nn.Conv2d(channels, channels, 3, padding=1),
        )
        nn.init.zeros_(self.body[-1].weight)
        nn.init.zeros_(self.body[-1].bias)

    def forward(self, d1: torch.Tensor, e1: torch.Tensor) -> torch.Tensor:
        return torch.relu(d1 + self.body(torch.cat([d1, e1], 1)))


class RefinerNet(nn.Module):
    """A four-level U-Net: uint8-range BGR FloatTensor[B, 3, H, W] → logits FloatTensor[B, 1, H, W].

    H and W must be multiples of 8. The full-resolution level has a single conv each way
    (it is the expensive one) and the deeper levels carry the context; ``strip_context`` adds
    a ``StripContext`` after the bottleneck and the first decoder level, ``local_context`` a
    ``LocalStripContext`` after each of those, ``full_res_block`` a ``FullResBlock`` before
    the head, ``wide_full_res_block`` a dilated one after it.
    """

    def __init__(
        self,
        base_channels: int = 16,
        strip_context: bool = False,
        full_res_block: bool = False,
        local_context: bool = False,
        wide_full_res_block: bool = False,
    ) -> None:
        super().__init__()
        b = base_channels
        self.fine = FullResBlock(b) if full_res_block else None
        self.fine2 = FullResBlock(b, dilation=2) if wide_full_res_block else None
        self.local4 = LocalStripContext(6 * b, LOCAL_WINDOWS[0]) if local_context else None
        self.local3 = LocalStripContext(4 * b, LOCAL_WINDOWS[1]) if local_context else None
        self.strip4 = StripContext(6 * b) if strip_context else None
        self.strip3 = StripContext(4 * b) if strip_context else None
        self.stem = nn.Sequential(
            nn.Conv2d(3, b, 3, padding=1, bias=False), nn.BatchNorm2d(b), nn.ReLU(inplace=True)
        )
        self.enc2 = _block(b, 2 * b)
        self.enc3 = _block(2 * b, 4 * b)
        self.enc4 = _block(4 * b, 6 * b)
        self.dec3 = _block(6 * b + 4 * b, 4 * b)
        self.dec2 = _block(4 * b + 2 * b, 2 * b)
        self.dec1 = nn.Sequential(
            nn.Conv2d(2 * b + b, b, 3, padding=1, bias=False),
            nn.BatchNorm2d(b),
            nn.ReLU(inplace=True),
        )
        self.head = nn.Conv2d(b, 1, 1)
        self.register_buffer("mean", torch.tensor([0.45, 0.45, 0.45]).view(1, 3, 1, 1) * 255)
        self.register_buffer("std", torch.tensor([0.25, 0.25, 0.25]).view(1, 3, 1, 1) * 255)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = (x - self.mean) / self.std
        e1 = self.stem(x)
        e2 = self.enc2(F.max_pool2d(e1, 2))
        e3 = self.enc3(F.max_pool2d(e2, 2))
        e4 = self.enc4(F.max_pool2d(e3, 2))
        if self.strip4 is not None:
            e4 = self.strip4(e4)
        if self.local4 is not None:
            e4 = self.local4(e4)
        d3 = self.dec3(torch.cat([F.interpolate(e4, scale_factor=2.0), e3], 1))
        if self.strip3 is not None:
            d3 = self.strip3(d3)
        if self.local3 is not None:
            d3 = self.local3(d3)
        d2 = self.dec2(torch.cat([F.interpolate(d3, scale_factor=2.0), e2], 1))
        d1 = self.dec1(torch.cat([F.interpolate(d2, scale_factor=2.0), e1], 1))
        if self.fine is not None:
            d1 = self.fine(d1, e1)
        if self.fine2 is not None:
            d1 = self.fine2(d1, e1)
        return self.head(d1)

    @classmethod
    def from_config(cls, cfg: RefinerConfig) -> RefinerNet:
        return cls(
            cfg.base_channels,
            cfg.strip_context,
            cfg.full_res_block,
            cfg.local_context,
            cfg.wide_full_res_block,
        )

    @staticmethod
    def grown_parts(cfg: RefinerConfig, file_cfg: dict[str, object]) -> tuple[str, ...]:
        """Prefixes of the parameters a refiner built from ``cfg`` has and one built from a
        file's config ``file_cfg`` lacks: the parts a training run grows (they start as
        identities)."""
        parts = []
        if cfg.strip_context and not file_cfg.get("strip_context"):
            parts.append("strip")
        if cfg.full_res_block and not file_cfg.get("full_res_block"):
            parts.append("fine.")
        if cfg.local_context and not file_cfg.get("local_context"):
            parts.append("local")
        if cfg.wide_full_res_block and not file_cfg.get("wide_full_res_block"):
            parts.append("fine2.")
        return tuple(parts)


# ----------------------------------------------------------------------------- geometry


@dataclass(frozen=True)
class CropFrame:
    cx: float
    cy: float
    dx: float  # unit axis
    dy: float
    width: int  # columns (along)
    height: int  # rows (across)
    along_step: float
    across_step: float = 1.0

    def crop_to_image(self) -> np.ndarray:
        """2x3 affine mapping crop (u, v) to image (x, y)."""
        sa, sc = self.along_step, self.across_step
        nx, ny = -self.dy, self.dx
        u0, v0 = (self.width - 1) / 2.0, (self.height - 1) / 2.0
        return np.array(
            [
                [self.dx * sa, nx * sc, self.cx - u0 * sa * self.dx - v0 * sc * nx],
                [self.dy * sa, ny * sc, self.cy - u0 * sa * self.dy - v0 * sc * ny],
            ],
            dtype=np.float64,
        )


@dataclass(frozen=True)
class Axis:
    cx: float
    cy: float
    dx: float
    dy: float
    t_min: float  # extent along the axis, image px from (cx, cy)
    t_max: float


def _principal_axis(pts: np.ndarray, w: np.ndarray) -> Axis:
    """Weighted principal axis of points (N, 2), ``w`` summing to 1, with their extent on it."""
    c = (pts * w[:, None]).sum(0)
    q = pts - c
    _, evecs = np.linalg.eigh((q * w[:, None]).T @ q)
    d = evecs[:, 1]
    if d[0] < 0 or (d[0] == 0 and d[1] < 0):  # a canonical sign: deterministic crops
        d = -d
    t = q @ d
    return Axis(float(c[0]), float(c[1]), float(d[0]), float(d[1]), float(t.min()), float(t.max()))


def axis_from_points(points: np.ndarray) -> Axis | None:
    """Principal axis of a polyline's points (u, v); None for fewer than 2 distinct ones."""
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    if len(pts) < 2 or np.ptp(pts, axis=0).max() < 1.0:
        return None
    return _principal_axis(pts, np.full(len(pts), 1.0 / len(pts)))


def mask_pixels(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``np.nonzero(mask)`` of a 2-D mask (rows, columns; row by row), by cv2.findNonZero:
    ~0.7 ms less a 640x480 mask, and inference takes five of them an image."""
    if mask.dtype == np.bool_:
        m = mask.view(np.uint8)
    elif mask.dtype == np.uint8:
        m = mask
    else:
        m = (mask != 0).view(np.uint8)
    pts = cv2.findNonZero(np.ascontiguousarray(m))
    if pts is None:
        empty = np.empty(0, np.intp)
        return empty, empty
    xy = pts.reshape(-1, 2).astype(np.intp)
    return xy[:, 1], xy[:, 0]


def axis_from_mask(mask: np.ndarray, weights: np.ndarray | None = None) -> Axis | None:
    """Principal axis of a mask's pixels (optionally weighted); None for fewer than 3 pixels."""
    ys, xs = mask_pixels(mask)
    if len(xs) < 3:
        return None
    pts = np.stack([xs, ys], 1).astype(np.float64)
    w = np.ones(len(xs)) if weights is None else weights[ys, xs].astype(np.float64)
    return _principal_axis(pts, w / w.sum())


def _line_extent_in_image(axis: Axis, width: int, height: int) -> tuple[float, float]:
    """Range of t for which c + t*d lies in the image rectangle."""
    lo, hi = -1e9, 1e9
    for c, d, size in ((axis.cx, axis.dx, width), (axis.cy, axis.dy, height)):
        if abs(d) < 1e-9:
            continue
        a, b = (-0.5 - c) / d, (size - 0.5 - c) / d
        lo, hi = max(lo, min(a, b)), min(hi, max(a, b))
    return lo, hi


def frame_for_axis(
    axis: Axis,
    image_w: int,
    image_h: int,
    cfg: RefinerConfig,
    across_step: float = 1.0,
    *,
    full_line: bool = False,
) -> CropFrame:
    """A crop covering the mask's extent plus a margin (or, with ``full_line``, the axis line's
    whole span in the image), clipped to the image."""
    lo, hi = _line_extent_in_image(axis, image_w, image_h)
    if full_line:
        t0, t1 = lo, hi
    else:
        t0 = max(axis.t_min - cfg.margin_px, lo)
        t1 = min(axis.t_max + cfg.margin_px, hi)
    if t1 - t0 < 32:
        t0, t1 = (t0 + t1) / 2 - 16, (t0 + t1) / 2 + 16
    cols = int(math.ceil((t1 - t0) / cfg.along_step / 8.0)) * 8
    tc = (t0 + t1) / 2
    return CropFrame(
        axis.cx + tc * axis.dx,
        axis.cy + tc * axis.dy,
        axis.dx,
        axis.dy,
        cols,
        cfg.crop_height,
        cfg.along_step,
        across_step,
    )


def sample_crop(
    image: np.ndarray, frame: CropFrame, interpolation: int = cv2.INTER_LINEAR
) -> np.ndarray:
    return cv2.warpAffine(
        image,
        frame.crop_to_image(),
        (frame.width, frame.height),
        flags=interpolation | cv2.WARP_INVERSE_MAP,
        borderMode=cv2.BORDER_REFLECT_101,
    )


def paste_back(prob: np.ndarray, frame: CropFrame, image_w: int, image_h: int) -> np.ndarray:
    """Crop probabilities → float32[H, W] image probabilities (0 outside the crop)."""
    return cv2.warpAffine(
        prob.astype(np.float32),
        frame.crop_to_image(),
        (image_w, image_h),
        flags=cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_CONSTANT,
        borderValue=0.0,
    )


# ----------------------------------------------------------------------------- inference


@torch.no_grad()
def elongation(mask: np.ndarray) -> float:
    """Ratio of the principal variances of a mask's pixels (a 10 x 300 px strip: ~900)."""
    ys, xs = mask_pixels(mask)
    if len(xs) < 3:
        return 0.0
    ev = np.linalg.eigvalsh(np.cov(np.stack([xs, ys]).astype(np.float64)))
    return float(ev[1] / max(ev[0], 1e-6))


def box_axes(box: tuple[float, float, float, float]) -> list[Axis]:
    """Where a straight seam can run in its box: either diagonal, or the long side."""
    x1, y1, x2, y2 = box
    cx, cy = (x1 + x2) / 2, (y1 + y2) / 2
    bw, bh = max(x2 - x1, 1.0), max(y2 - y1, 1.0)
    half = math.hypot(bw, bh) / 2
    dirs = [(bw, bh), (bw, -bh), (1.0, 0.0) if bw >= bh else (0.0, 1.0)]
    axes = []
    for dx, dy in dirs:
        n = math.hypot(dx, dy)
        axes.append(Axis(cx, cy, dx / n, dy / n, -half, half))
    return axes


def run_frame(
    net: Callable[[torch.Tensor], torch.Tensor],
    image: np.ndarray,
    frame: CropFrame,
    device: torch.device | str,
    flips: int = 1,
) -> np.ndarray:
    """The refiner's probabilities over one crop frame, pasted back into the image: float32[H, W].

    ``flips`` 2 or 3 also runs the crop mirrored across the seam (and along it) in the same
    batch and averages the three maps: the strip's edges from both sides, ~0.5 % mean IoU."""
    h, w = image.shape[:2]
    crop = sample_crop(image, frame)
    views = [crop, crop[::-1], crop[:, ::-1]][: max(1, min(3, flips))]
    x = torch.from_numpy(np.ascontiguousarray(np.stack(views))).to(device)
    p = torch.sigmoid(net(x.permute(0, 3, 1, 2).float()))[:, 0].float().cpu().numpy()
    prob = p[0]
    if len(views) > 1:
        unflip = (lambda a: a, lambda a: a[::-1], lambda a: a[:, ::-1])
        prob = np.mean([unflip[k](p[k]) for k in range(len(views))], axis=0)
    return paste_back(prob, frame, w, h)


def run_frames(
    net: Callable[[torch.Tensor], torch.Tensor],
    image: np.ndarray,
    frames: list[CropFrame],
    device: torch.device | str,
    flips: int = 1,
) -> list[np.ndarray]:
    """``run_frame`` over several frames, concurrently where ``net`` can run crops side by side
    (``OnnxRefiner.concurrent``); the same maps either way."""
    concurrent = getattr(net, "concurrent", None)
    if concurrent is None:
        return [run_frame(net, image, f, device, flips) for f in frames]
    return concurrent(lambda n, f: run_frame(n, image, f, device, flips), frames)


def seam_pieces(mask: np.ndarray, max_gap_px: float) -> np.ndarray:
    """The seam's pieces of a refined mask: its largest blob, the blobs along that blob's line
    (within two of its widths across it: the pieces of a broken or partly cleaned seam, at any
    gap), and, in turn, every other blob within ``max_gap_px`` of those kept.

    Why: the refiner's crops span the seam's whole line across the image, so an edge beside
    the seam's end can come back in the same mask 100 px off it (test set seed 303). A rule on
    the gap alone cut partly cleaned seams into their largest piece (tuning set: 4 of their
    seams then lost their score)."""
    from scipy import ndimage

    n, labels, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=8)
    if n <= 2:
        return mask
    main = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    axis = axis_from_mask(labels == main)
    kept = np.zeros(n, bool)
    kept[main] = True
    if axis is not None:
        length = max(axis.t_max - axis.t_min, 1.0)
        width = float(stats[main, cv2.CC_STAT_AREA]) / length
        ys, xs = mask_pixels(labels != 0)
        across = np.abs((xs - axis.cx) * -axis.dy + (ys - axis.cy) * axis.dx)
        lab = labels[ys, xs]
        med = np.asarray(ndimage.median(across, lab, index=np.arange(n)))
        kept |= med <= max(2.0 * width, 6.0)
        kept[0] = False
    while not kept[1:].all():
        away = cv2.distanceTransform((~kept[labels]).astype(np.uint8), cv2.DIST_L2, 5)
        near = np.asarray(ndimage.minimum(away, labels, index=np.arange(n))) <= max_gap_px
        near[0] = False
        if not (near & ~kept).any():
            break
        kept |= near
    out: np.ndarray = kept[labels]
    return out


@torch.no_grad()
def refine_mask(
    net: Callable[[torch.Tensor], torch.Tensor],
    image: np.ndarray,
    rough: np.ndarray,
    cfg: RefinerConfig,
    *,
    device: torch.device | str = "cpu",
    passes: int = 2,
    candidates: list[Axis] | None = None,
    full_line_passes: bool = True,
    last_pass_flips: int = 1,
    last_pass_scales: tuple[float, ...] = (1.0,),
    first_pass_scale: float = 1.0,
    max_gap_px: float | None = None,
) -> tuple[np.ndarray, float]:
    """Refined bool[H, W] mask and its mean probability; empty mask if the refiner sees no seam.

    The first pass's crop spans the rough axis line across the whole image, so a detection that
    covers only part of the seam still gets all of it (the refiner learnt where seams end). With
    ``candidates`` (other axes the seam may follow, e.g. ``box_axes``) the first pass tries each
    and keeps the one whose crop holds the most seam probability: a crop across the seam shows
    a short stub, one along it the whole strip. Later passes re-estimate the axis from the
    previous mask, far more accurate than the detector's, so the seam lies centred and level;
    with ``full_line_passes`` their crops span that axis across the whole image too, so a seam
    the first (tilted) crop cut short is found whole. ``last_pass_flips``: test-time mirroring
    of the last pass (see ``run_frame``). ``last_pass_scales``: the last pass runs once per
    scale, its crop's along and across steps times it (0.7: zoomed in), and averages the maps;
    ``first_pass_scale`` zooms the first pass's crop the same way. ``max_gap_px``: only the
    seam's pieces are kept (``seam_pieces``).
    """
    h, w = image.shape[:2]
    first = [a for a in [axis_from_mask(rough.astype(bool)), *(candidates or [])] if a is not None]
    best_prob, best_mass = None, 0.0
    first_cfg = replace(cfg, along_step=cfg.along_step * first_pass_scale)
    frames = [frame_for_axis(a, w, h, first_cfg, first_pass_scale, full_line=True) for a in first]
    for prob_img in run_frames(net, image, frames, device):
        mass = float(prob_img[prob_img > cfg.threshold].sum())
        if mass > best_mass:
            best_prob, best_mass = prob_img, mass
    if best_prob is None or best_mass < 3:
        return np.zeros((h, w), bool), 0.0
    prob_img = best_prob
    mask = prob_img > cfg.threshold
    for k in range(max(1, passes) - 1):
        axis = axis_from_mask(mask)
        if axis is None:
            break
        last = k == passes - 2
        frames = [
            frame_for_axis(
                axis,
                w,
                h,
                replace(cfg, along_step=cfg.along_step * s),
                s,
                full_line=full_line_passes,
            )
            for s in (last_pass_scales if last else (1.0,))
        ]
        maps = run_frames(net, image, frames, device, last_pass_flips if last else 1)
        prob_img = np.mean(maps, axis=0)
        new_mask = prob_img > cfg.threshold
        if new_mask.sum() < 3:
            return np.zeros((h, w), bool), 0.0
        mask = new_mask
    if max_gap_px is not None:
        mask = seam_pieces(mask, max_gap_px)
    return mask, float(prob_img[mask].mean())


# ----------------------------------------------------------------------------- training data


def line_axes(image: np.ndarray, *, min_length: float = 60.0, max_lines: int = 24) -> list[Axis]:
    """Long straight edges in an image (Canny + probabilistic Hough), longest first.

    Why: the detector's false seams lie along lines — the cleaned weld line and knife traces,
    grooves, wall edges, shadows. The refiner decides whether a crop along such a line holds a
    seam, so it is trained on crops along an image's own lines as well as along its seams.
    """
    grey = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY) if image.ndim == 3 else image
    grey = cv2.GaussianBlur(grey, (5, 5), 1.2)
    med = float(np.median(grey))
    edges = cv2.Canny(grey, max(5.0, 0.33 * med), max(15.0, 0.66 * med + 10))
    segs = cv2.HoughLinesP(
        edges, 1, math.pi / 360, threshold=40, minLineLength=min_length, maxLineGap=6
    )
    if segs is None:
        return []
    segs = np.asarray(segs, dtype=np.float64).reshape(-1, 4)
    lengths = np.hypot(segs[:, 2] - segs[:, 0], segs[:, 3] - segs[:, 1])
    out: list[Axis] = []
    for k in np.argsort(-lengths)[:max_lines]:
        x1, y1, x2, y2 = segs[k]
        half = lengths[k] / 2
        out.append(
            Axis(
                (x1 + x2) / 2,
                (y1 + y2) / 2,
                (x2 - x1) / lengths[k],
                (y2 - y1) / lengths[k],
                -half,
                half,
            )
        )
    return out


NO_SEAM_HINT_P = 0.6
# training crops' scales (image px per crop px), log-uniform; inference's first pass looks at
# 0.8 (inference.first_pass_scale), its last at 0.8-0.58 (inference.refine_scales)
TRAIN_SCALE_RANGE = (0.55, 1.1)
NO_SEAM_LINE_P = 0.8


def training_crop(
    image: np.ndarray,
    masks: np.ndarray,
    rng: np.random.Generator,
    cfg: RefinerConfig,
    lines: list[Axis] | None = None,
    line_p: float = 0.0,
    hints: list[Axis] | None = None,
    scale_range: tuple[float, float] = TRAIN_SCALE_RANGE,
) -> tuple[np.ndarray, np.ndarray]:
    """One (crop uint8[H, L, 3], target float32[H, L]) pair around a jittered seam axis.

    The jitter (angle, offset, scale) covers what the detector's rough mask gets wrong; the
    window slides along the seam past its ends so the refiner learns where a seam stops. With
    probability ``line_p`` the crop follows one of the image's ``lines`` instead (hard
    negatives, or the seam itself when the line is the seam's edge). On an image without a seam
    it follows one of the ``hints`` (where the seam was, where the detector saw one) with
    probability ``NO_SEAM_HINT_P``, else a line with probability ``NO_SEAM_LINE_P``. Otherwise with no seam (negatives, 10 %
    of samples anyway) the crop lies at a random place and angle.
    """
    h, w = image.shape[:2]
    union = masks.max(0) if len(masks) else np.zeros((h, w), np.uint8)
    scale = float(np.exp(rng.uniform(math.log(scale_range[0]), math.log(scale_range[1]))))
    axis = None
    # an image without a seam teaches only where its false seams lie: where the seam was (the
    # knife trace, the weld line) or the detector saw one (``hints``), or along its lines
    if lines and rng.random() < line_p:
        axis = lines[int(rng.integers(len(lines)))]
    elif not len(masks) and hints and rng.random() < NO_SEAM_HINT_P:
        axis = hints[int(rng.integers(len(hints)))]
    elif not len(masks) and lines and rng.random() < NO_SEAM_LINE_P:
        axis = lines[int(rng.integers(len(lines)))]
    elif len(masks) and rng.random() > 0.1:
        axis = axis_from_mask(masks[int(rng.integers(len(masks)))])
    if axis is None:
        a = rng.uniform(0, math.pi)
        axis = Axis(rng.uniform(0, w), rng.uniform(0, h), math.cos(a), math.sin(a), -50.0, 50.0)
        t_c, off, angle = 0.0, 0.0, 0.0
    else:
        t_c = rng.uniform(axis.t_min - 40, axis.t_max + 40)
        off = rng.uniform(-12, 12)
        angle = float(np.clip(rng.normal(0, math.radians(4)), -math.radians(10), math.radians(10)))
    ca, sa = math.cos(angle), math.sin(angle)
    dx, dy = axis.dx * ca - axis.dy * sa, axis.dx * sa + axis.dy * ca
    nx, ny = -axis.dy, axis.dx
    frame = CropFrame(
        axis.cx + t_c * axis.dx + off * nx,
        axis.cy + t_c * axis.dy + off * ny,
        dx,
        dy,
        cfg.train_length,
        cfg.crop_height,
        cfg.along_step * scale,
        scale,
    )
    crop = sample_crop(image, frame)
    target = sample_crop(union.astype(np.float32), frame)
    if rng.random() < 0.5:
        crop, target = crop[::-1], target[::-1]
    if rng.random() < 0.5:
        crop, target = crop[:, ::-1], target[:, ::-1]
    return np.ascontiguousarray(crop), np.ascontiguousarray(target)


# crops with less seam than this (a tip at the crop's end) get no Dice of their own: its
# ratio is noise at a few pixels
MIN_DICE_PX = 20.0
# the most a hard crop may weigh against the batch's mean crop: an unreadable crop (a seam
# nothing in the image shows) must not take over a batch
MAX_HARD_WEIGHT = 4.0


def refiner_loss(
    logits: torch.Tensor,
    target: torch.Tensor,
    *,
    dice: Literal["batch", "crop"] = "batch",
    edge_weight: float = 0.0,
    dice_weight: float = 0.5,
    hard_weight: float = 0.0,
) -> torch.Tensor:
    """BCE on soft (bilinearly sampled) targets + soft Dice, which optimises overlap directly.

    ``dice="batch"``: one Dice over the whole batch (what stages 1-10 trained with), in which a
    wide seam's crop outweighs a narrow one's and a stretch missed on one crop is diluted by
    the others. ``"crop"``: each crop holding at least ``MIN_DICE_PX`` of seam gets its own
    Dice and they are averaged, so a narrow seam's one-pixel edge error and a faint seam found
    only in stretches cost what they cost that seam's IoU. ``edge_weight`` > 0 weighs BCE
    ``1 + edge_weight`` within a pixel of the target's boundary (where IoU 0.9 is won or
    lost on a 7 px strip). Stage 11 (55 min from stage 10 with "crop", weight 1, edge weight
    1; configs/train_seam_refiner_crop_dice.yaml): the held-out renderer's AP50 0.868 ->
    0.940 (11 seams lost -> 4), AP90 0.647 -> 0.776; our fresh set's AP90 the same (0.785 ->
    0.786), the bench set's 0.861 -> 0.827.

    ``hard_weight`` > 0 (with ``dice="crop"``): each crop's loss (its edge-weighted BCE plus its
    Dice) is weighed by (its loss / the batch's mean) ** hard_weight, normalised to mean 1 and
    capped at ``MAX_HARD_WEIGHT`` (online hard-example weighting). Why: the seams still under
    IoU 0.9 are whole images' worth of crops with one systematic width error (a low-contrast
    foil's edge read a pixel out), while most crops are already right. Stage 16
    (configs/train_seam_refiner_hard.yaml) measured it: no AP90 gained."""
    if dice not in ("batch", "crop"):
        raise ValueError(f"refiner dice: expected 'batch' or 'crop', got {dice!r}")
    if hard_weight > 0:
        if dice != "crop":
            raise ValueError("refiner hard_weight needs dice='crop' (a loss per crop)")
        return _hard_weighted_loss(logits, target, edge_weight, dice_weight, hard_weight)
    if edge_weight > 0:
        weight = _edge_weights(target, edge_weight)
        per_px = F.binary_cross_entropy_with_logits(logits, target, reduction="none")
        bce = (per_px * weight).sum() / weight.sum()
    else:
        bce = F.binary_cross_entropy_with_logits(logits, target)
    p = torch.sigmoid(logits)
    if dice == "batch":
        inter = (p * target).sum()
        loss_dice = 1 - (2 * inter + 1.0) / (p.sum() + target.sum() + 1.0)
    else:
        dims = tuple(range(1, target.dim()))
        t_sum = target.sum(dim=dims)
        inter = (p * target).sum(dim=dims)
        per_crop = 1 - (2 * inter + 1.0) / (p.sum(dim=dims) + t_sum + 1.0)
        has = t_sum >= MIN_DICE_PX
        loss_dice = per_crop[has].mean() if bool(has.any()) else p.sum() * 0.0
    return bce + dice_weight * loss_dice


def _edge_weights(target: torch.Tensor, edge_weight: float) -> torch.Tensor:
    """1 + ``edge_weight`` within a pixel of the target's boundary, 1 elsewhere."""
    hi = F.max_pool2d(target, 3, stride=1, padding=1)
    lo = -F.max_pool2d(-target, 3, stride=1, padding=1)
    return 1.0 + edge_weight * ((hi - lo) > 0.05).to(target.dtype)


def _hard_weighted_loss(
    logits: torch.Tensor,
    target: torch.Tensor,
    edge_weight: float,
    dice_weight: float,
    hard_weight: float,
) -> torch.Tensor:
    dims = tuple(range(1, target.dim()))
    per_px = F.binary_cross_entropy_with_logits(logits, target, reduction="none")
    weight = _edge_weights(target, edge_weight)
    bce = (per_px * weight).sum(dim=dims) / weight.sum(dim=dims)
    p = torch.sigmoid(logits)
    t_sum = target.sum(dim=dims)
    inter = (p * target).sum(dim=dims)
    per_dice = 1 - (2 * inter + 1.0) / (p.sum(dim=dims) + t_sum + 1.0)
    per_crop = bce + dice_weight * torch.where(t_sum >= MIN_DICE_PX, per_dice, 0.0)
    rel = (per_crop / per_crop.mean().clamp_min(1e-8)).detach()
    w = rel.pow(hard_weight)
    w = (w / w.mean().clamp_min(1e-8)).clamp(max=MAX_HARD_WEIGHT)
    return (w * per_crop).mean()
