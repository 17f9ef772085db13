"""Orientation-normalised crops: geometry round trip, axis estimate, the refiner's shapes."""

from __future__ import annotations

import math
from collections.abc import Callable

import cv2
import numpy as np
import pytest
import torch
from hypothesis import given
from hypothesis import strategies as st

from app.errors import InputError
from models.seam.checkpoint import load_state_checked
from models.seam.infer import mask_iou
from models.seam.refine import (
    FullResBlock,
    RefinerConfig,
    RefinerNet,
    axis_from_mask,
    axis_from_points,
    frame_for_axis,
    mask_pixels,
    paste_back,
    sample_crop,
    training_crop,
)


def _strip(angle_deg: float, width: int = 10) -> np.ndarray:
    mask = np.zeros((480, 640), np.uint8)
    a = math.radians(angle_deg)
    d = np.array([math.cos(a), math.sin(a)])
    c = np.array([320.0, 240.0])
    p0, p1 = c - 180 * d, c + 180 * d
    cv2.line(mask, tuple(np.round(p0).astype(int)), tuple(np.round(p1).astype(int)), 1, width)
    return mask


@given(st.floats(0, 180))
def test_axis_follows_the_strip(angle: float) -> None:
    axis = axis_from_mask(_strip(angle))
    assert axis is not None
    found = math.degrees(math.atan2(axis.dy, axis.dx)) % 180
    assert min(abs(found - angle), 180 - abs(found - angle)) < 1.0
    assert 340 < axis.t_max - axis.t_min < 380


@given(st.floats(0, 180))
def test_crop_and_paste_back_round_trip(angle: float) -> None:
    """A mask sampled into the rotated crop and warped back keeps IoU > 0.95: the crop
    geometry loses no precision across the strip."""
    mask = _strip(angle)
    cfg = RefinerConfig(along_step=1.0)
    axis = axis_from_mask(mask)
    assert axis is not None
    frame = frame_for_axis(axis, 640, 480, cfg)
    crop = sample_crop(mask.astype(np.float32), frame)
    assert crop.shape == (cfg.crop_height, frame.width)
    # in the crop the strip is horizontal and centred: its rows are the middle ones
    rows = crop.sum(1)
    assert abs(np.average(np.arange(len(rows)), weights=rows) - (cfg.crop_height - 1) / 2) < 1.0
    back = paste_back(crop, frame, 640, 480) > 0.5
    assert mask_iou(back, mask.astype(bool)) > 0.95


def test_refiner_shapes_and_training_crop() -> None:
    net = RefinerNet(8).eval()
    with torch.no_grad():
        y = net(torch.rand(2, 3, 96, 64) * 255)
    assert y.shape == (2, 1, 96, 64)
    rng = np.random.default_rng(0)
    image = np.full((480, 640, 3), 100, np.uint8)
    crop, target = training_crop(image, _strip(30)[None], rng, RefinerConfig())
    assert crop.shape == (96, 128, 3) and target.shape == (96, 128)
    assert target.min() >= 0.0 and target.max() <= 1.0


def test_training_crop_samples_within_its_scale_range() -> None:
    """A crop at scale s samples s px per row, so a 10 px strip spans 10 / s rows of the
    target: the scale range a recipe sets is the one the refiner is trained at."""
    image = np.full((480, 640, 3), 100, np.uint8)
    masks = _strip(0, width=10)[None]

    def rows_covered(scale: float) -> float:
        rng = np.random.default_rng(1)
        widths = []
        for _ in range(40):
            _, target = training_crop(
                image, masks, rng, RefinerConfig(), scale_range=(scale, scale)
            )
            cols = target.sum(0)
            if cols.max() > 0:
                widths.append(float(np.median(cols[cols > 0.5 * cols.max()])))
        return float(np.median(widths))

    assert rows_covered(0.5) == pytest.approx(2 * rows_covered(1.0), rel=0.1)
    assert rows_covered(1.0) == pytest.approx(10.0, abs=1.5)


@pytest.mark.parametrize(
    ("parent", "part", "prefix", "last_convs"),
    [
        # stage 10 grew the row context, 12 the full-resolution block, 13 the windowed
        # context, 15 the dilated full-resolution block
        ({}, "strip_context", "strip", lambda n: [n.strip4.mix[-1], n.strip3.mix[-1]]),
        ({"strip_context": True}, "full_res_block", "fine.", lambda n: [n.fine.body[-1]]),
        (
            {"strip_context": True, "full_res_block": True},
            "local_context",
            "local",
            lambda n: [n.local4.mix[-1], n.local3.mix[-1]],
        ),
        (
            {"strip_context": True, "full_res_block": True, "local_context": True},
            "wide_full_res_block",
            "fine2.",
            lambda n: [n.fine2.body[-1]],
        ),
    ],
)
def test_a_grown_part_starts_as_the_refiner_it_grows_from(
    parent: dict[str, bool],
    part: str,
    prefix: str,
    last_convs: Callable[[RefinerNet], list[torch.nn.Conv2d]],
) -> None:
    torch.manual_seed(0)
    base = RefinerNet.from_config(RefinerConfig(**parent)).eval()
    cfg = RefinerConfig(**parent, **{part: True})
    grown = RefinerNet.from_config(cfg).eval()
    parts = RefinerNet.grown_parts(cfg, parent)
    assert parts == (prefix,)
    with pytest.raises(InputError, match="missing"):
        load_state_checked(grown, base.state_dict(), "base.pt", "refiner")
    load_state_checked(grown, base.state_dict(), "base.pt", "refiner", may_lack=parts)
    x = torch.rand(1, 3, 96, 384) * 255
    with torch.no_grad():
        assert torch.equal(grown(x), base(x))
        for conv in last_convs(grown):
            conv.weight.normal_(0, 0.3)
        assert not torch.allclose(grown(x), base(x))


@pytest.mark.parametrize(("dilation", "reach"), [(1, 2), (2, 3)])
def test_full_res_block_window(dilation: int, reach: int) -> None:
    # the plain block decides each pixel from a 5 x 5 window, the dilated one from 7 x 7
    torch.manual_seed(0)
    block = FullResBlock(4, dilation=dilation).eval()
    with torch.no_grad():
        block.body[-1].weight.normal_(0, 0.5)
        d1, e1 = torch.rand(1, 4, 15, 15), torch.rand(1, 4, 15, 15)
        base = block(d1, e1)[0, :, 7, 7]
        for offset, reaches in ((reach, True), (reach + 1, False)):
            moved = e1.clone()
            moved[0, :, 7, 7 + offset] += 5.0
            changed = not torch.allclose(block(d1, moved)[0, :, 7, 7], base)
            assert changed == reaches, (offset, changed)


def test_local_context_sees_only_its_window_along_the_row() -> None:
    # unlike the row context, a change at one end of a crop row reaches only half a window
    # further along it through the windowed one
    from models.seam.refine import LocalStripContext

    torch.manual_seed(0)
    ctx = LocalStripContext(4, 5).eval()
    with torch.no_grad():
        ctx.mix[-1].weight.normal_(0, 0.5)
        x = torch.rand(1, 4, 6, 48)
        y = x.clone()
        y[..., :4] += 3.0
        a, b = ctx(x), ctx(y)
    # columns 4-5 see the changed 0-3 only through the window (half of 5 wide), 6 on do not
    assert not torch.allclose(a[..., 4:6], b[..., 4:6])
    assert torch.equal(a[..., 6:], b[..., 6:])
    with pytest.raises(ValueError, match="odd"):
        LocalStripContext(4, 4)


def test_strip_context_carries_a_row_along_the_whole_crop() -> None:
    # what lies at one end of a crop row reaches the other end only through the row context:
    # the plain U-Net's window is far shorter than 384 columns
    torch.manual_seed(0)
    nets = [RefinerNet(8).eval(), RefinerNet(8, strip_context=True).eval()]
    with torch.no_grad():
        for p in nets[1].strip4.mix[-1].parameters():
            p.normal_(0, 0.3)
        x = torch.full((1, 3, 96, 384), 120.0)
        y = x.clone()
        y[..., 40:56, :32] = 250.0  # a bright stretch at the crop's left end
        far = [(net(y) - net(x))[..., 300:].abs().max().item() for net in nets]
    assert far[0] < 1e-5 < far[1]


def test_box_axes_and_elongation() -> None:
    from models.seam.refine import box_axes, elongation

    axes = box_axes((100.0, 50.0, 400.0, 350.0))
    assert len(axes) == 3
    for a in axes:
        assert math.hypot(a.dx, a.dy) == pytest.approx(1.0)
        assert (a.cx, a.cy) == (250.0, 200.0)
    assert {round(math.degrees(math.atan2(a.dy, a.dx))) % 180 for a in axes[:2]} == {45, 135}
    assert elongation(_strip(30)) > 300
    blob = np.zeros((100, 100), np.uint8)
    blob[30:60, 30:60] = 1
    assert elongation(blob) < 1.5


def test_refined_score_rewards_long_confident_masks() -> None:
    from models.seam.infer import refined_score

    long, stub = _strip(0).astype(bool), np.zeros((480, 640), bool)
    stub[200:210, 300:340] = True
    assert refined_score(long, 0.9, 300.0) == pytest.approx(0.9)
    assert refined_score(stub, 0.9, 300.0) < 0.15


@given(st.floats(0, 180), st.floats(40, 300))
def test_axis_from_points_follows_a_polyline(angle: float, half: float) -> None:
    a = math.radians(angle)
    d = np.array([math.cos(a), math.sin(a)])
    t = np.linspace(-half, half, 30)
    pts = np.array([320.0, 240.0]) + t[:, None] * d + np.sin(t / 9.0)[:, None] * [-d[1], d[0]]
    axis = axis_from_points(pts)
    assert axis is not None
    assert abs(abs(axis.dx * d[0] + axis.dy * d[1]) - 1) < 1e-3
    assert axis.t_max - axis.t_min == pytest.approx(2 * half, rel=0.02)
    assert axis_from_points(np.array([[5.0, 5.0], [5.2, 5.1]])) is None


def _follows_line(crop: np.ndarray) -> bool:
    """The bright line runs along the crop's length (a horizontal band), not across it."""
    rows, cols = np.nonzero(crop[..., 0] > 128)
    return len(rows) > 150 and np.ptp(cols) > 40 and rows.std() < 6


def test_crops_on_a_seamless_image_follow_the_hint() -> None:
    image = np.zeros((480, 640, 3), np.uint8)
    cv2.line(image, (100, 100), (540, 380), (255, 255, 255), 3)
    hint = axis_from_points(np.array([[100.0, 100.0], [540.0, 380.0]]))
    assert hint is not None
    cfg, none = RefinerConfig(), np.zeros((0, 480, 640), np.uint8)

    def share(hints: list | None) -> float:
        rng = np.random.default_rng(1)
        crops = [training_crop(image, none, rng, cfg, [], 0.0, hints)[0] for _ in range(60)]
        return float(np.mean([_follows_line(c) for c in crops]))

    assert share([hint]) > 0.4  # NO_SEAM_HINT_P of the crops, less those slid past its ends
    assert share(None) < 0.1  # random places and angles


def test_mirrored_views_are_unflipped_before_averaging() -> None:
    from models.seam.refine import Axis, run_frame

    class Half(torch.nn.Module):
        """Sure of a seam in one half of the crop: its upper rows, or (along) its first columns."""

        def __init__(self, along: bool) -> None:
            super().__init__()
            self.along = along

        def forward(self, x: torch.Tensor) -> torch.Tensor:
            b, _, h, w = x.shape
            if self.along:
                idx = torch.arange(w).view(1, 1, 1, w).expand(b, 1, h, w)
                return torch.where(idx < w // 2, 8.0, -8.0)
            idx = torch.arange(h).view(1, 1, h, 1).expand(b, 1, h, w)
            return torch.where(idx < h // 2, 8.0, -8.0)

    image = np.zeros((200, 300, 3), np.uint8)
    frame = frame_for_axis(Axis(150.0, 100.0, 1.0, 0.0, -100, 100), 300, 200, RefinerConfig())
    rows, cols = slice(60, 140), slice(20, 280)
    upper, lower = (slice(60, 95), cols), (slice(105, 140), cols)
    one = run_frame(Half(False), image, frame, "cpu", flips=1)
    assert one[upper].min() > 0.99 and one[lower].max() < 0.01  # the crop's rows run down
    # mirrored across the seam, each pixel is in the upper half in one view only
    assert np.allclose(run_frame(Half(False), image, frame, "cpu", flips=2)[rows, cols], 0.5)
    three = run_frame(Half(True), image, frame, "cpu", flips=3)
    # along: the first two views agree, the third is mirrored end to end
    assert np.allclose(three[rows, 20:140], 2 / 3, atol=1e-3)
    assert np.allclose(three[rows, 160:280], 1 / 3, atol=1e-3)


def test_seam_pieces_keep_the_line_and_drop_a_blob_off_it() -> None:
    """A strip broken 120 px (a partly cleaned seam), a speck beside a break, and an edge
    100 px off the seam's end: the strip's pieces and the speck stay, the edge goes."""
    from models.seam.refine import seam_pieces

    m = np.zeros((480, 640), np.uint8)
    cv2.line(m, (100, 100), (300, 200), 1, 9)  # the main piece
    cv2.line(m, (420, 260), (520, 310), 1, 9)  # in line, 120 px on
    cv2.circle(m, (330, 190), 4, 1, -1)  # a speck beside the line, 25 px from the main piece
    cv2.line(m, (60, 260), (90, 330), 1, 5)  # an edge 100 px off the seam's end
    out = seam_pieces(m.astype(bool), 50.0)
    assert out[200, 300]  # the main piece
    assert out[285, 470] and out[190, 330] and not out[295, 75]
    assert out.sum() == m.sum() - int(m[255:335, 55:95].sum())
    single = np.zeros((480, 640), bool)
    single[100:110, 100:300] = True
    assert seam_pieces(single, 50.0) is single


@pytest.mark.parametrize("dtype", [np.bool_, np.uint8, np.int32, np.float32])
def test_mask_pixels_are_nonzero_in_order(dtype: type) -> None:
    m = (np.random.default_rng(1).random((48, 64)) < 0.1).astype(dtype)
    for view in (m, m[:, 3:50], np.zeros_like(m)):
        got, want = mask_pixels(view), np.nonzero(view)
        assert all(np.array_equal(g, w) for g, w in zip(got, want, strict=True))


def test_zoomed_last_pass_maps_back_onto_the_strip() -> None:
    """``last_pass_scales``: the last pass also runs on a crop zoomed in 0.7x (more columns
    along, finer rows across), and the averaged map lies on the strip as the unzoomed one does:
    the zoomed frame's geometry maps back exactly."""
    from models.seam.refine import refine_mask

    seen: list[tuple[int, int]] = []

    def bright(x: torch.Tensor) -> torch.Tensor:  # "seam" wherever the crop is bright
        seen.append((int(x.shape[-2]), int(x.shape[-1])))
        return (x.mean(1, keepdim=True) - 127.5) / 4.0

    strip = _strip(30.0, width=12)
    image = np.repeat(strip[..., None] * 255, 3, axis=2).astype(np.uint8)
    cfg = RefinerConfig()
    plain, _ = refine_mask(bright, image, strip > 0, cfg, passes=2)
    n_plain = len(seen)
    zoomed, _ = refine_mask(bright, image, strip > 0, cfg, passes=2, last_pass_scales=(1.0, 0.7))
    calls = seen[n_plain:]
    assert len(calls) == n_plain + 1  # one more run of the last pass
    (h1, w1), (h07, w07) = calls[-2], calls[-1]
    assert h1 == h07 == cfg.crop_height
    assert abs(0.7 * w07 - w1) <= 8  # the same length of line (columns round up to 8s)
    assert mask_iou(plain, strip > 0) > 0.9
    assert mask_iou(zoomed, strip > 0) > 0.9
    assert mask_iou(zoomed, plain) > 0.95


@pytest.mark.parametrize("value", [[], [0.2], [1.0, 2.0], "1.0", None, ["x"]])
def test_refine_scales_must_be_zoom_factors(value: object) -> None:
    from app.errors import InputError
    from models.seam.infer import _scales

    with pytest.raises(InputError, match=r"inference\.refine_scales"):
        _scales(value)


def test_a_bad_refine_scales_setting_fails_at_load() -> None:
    from app.errors import InputError
    from models.seam.build import build_segmenter
    from models.seam.infer import SeamSegmenter

    det = build_segmenter(architecture="mobilenet_v3_fpn_cpu")
    with pytest.raises(InputError, match=r"inference\.refine_scales"):
        SeamSegmenter(det, None, RefinerConfig(), {"refine_scales": [3.0]})


def test_zoomed_first_pass_maps_back_onto_the_strip() -> None:
    """``first_pass_scale`` 0.8: the first pass's crop has 1/0.8 the columns and its map still
    lies on the strip."""
    from models.seam.refine import refine_mask

    seen: list[int] = []

    def bright(x: torch.Tensor) -> torch.Tensor:
        seen.append(int(x.shape[-1]))
        return (x.mean(1, keepdim=True) - 127.5) / 4.0

    strip = _strip(30.0, width=12)
    image = np.repeat(strip[..., None] * 255, 3, axis=2).astype(np.uint8)
    plain, _ = refine_mask(bright, image, strip > 0, RefinerConfig(), passes=1)
    zoomed, _ = refine_mask(
        bright, image, strip > 0, RefinerConfig(), passes=1, first_pass_scale=0.8
    )
    assert len(seen) == 2 and abs(0.8 * seen[1] - seen[0]) <= 8
    assert mask_iou(zoomed, strip > 0) > 0.9 and mask_iou(zoomed, plain) > 0.95


@pytest.mark.parametrize("value", [0.2, 2.0, "0.8", None, [0.8], True])
def test_a_bad_first_pass_scale_fails_at_load(value: object) -> None:
    from app.errors import InputError
    from models.seam.build import build_segmenter
    from models.seam.infer import SeamSegmenter

    det = build_segmenter(architecture="mobilenet_v3_fpn_cpu")
    with pytest.raises(InputError, match=r"inference\.first_pass_scale"):
        SeamSegmenter(det, None, RefinerConfig(), {"first_pass_scale": value})
