"""The refiner through ONNX Runtime gives the torch module's output (parity), and the segmenter
picks its runtime as configured."""

from __future__ import annotations

import threading
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch

from app.errors import InputError
from models.seam.build import build_segmenter
from models.seam.infer import SeamSegmenter
from models.seam.refine import RefinerConfig, RefinerNet

pytest.importorskip("onnxruntime")


def _refiner(
    strip_context: bool = False,
    full_res_block: bool = False,
    local_context: bool = False,
    wide_full_res_block: bool = False,
) -> RefinerNet:
    torch.manual_seed(0)
    net = RefinerNet(8, strip_context, full_res_block, local_context, wide_full_res_block)
    # non-trivial batch-norm statistics, so the export must carry them
    with torch.no_grad():
        for m in net.modules():
            if isinstance(m, torch.nn.BatchNorm2d):
                m.running_mean.uniform_(-0.5, 0.5)
                m.running_var.uniform_(0.5, 2.0)
        # off zero, so the row contexts count
        for strip in (net.strip4, net.strip3, net.local4, net.local3):
            if strip is not None:
                strip.mix[-1].weight.normal_(0, 0.1)
        for fine in (net.fine, net.fine2):
            if fine is not None:
                fine.body[-1].weight.normal_(0, 0.1)
    return net.eval()


GROWN = [
    (False, False, False, False),
    (True, False, False, False),
    (True, True, False, False),
    (True, True, True, False),
    (True, True, True, True),
]


@pytest.mark.parametrize("grown", GROWN)
@pytest.mark.parametrize("shape", [(96, 128), (64, 384), (96, 48)])
def test_onnx_refiner_matches_torch(
    shape: tuple[int, int], grown: tuple[bool, bool, bool, bool]
) -> None:
    from models.seam.onnx_runtime import OnnxRefiner

    net = _refiner(*grown)
    runner = OnnxRefiner(net, threads=1)
    x = torch.rand(2, 3, *shape) * 255
    with torch.no_grad():
        want = net(x)
    got = runner(x)
    assert got.shape == want.shape
    assert torch.allclose(got, want, atol=1e-3, rtol=1e-4), float((got - want).abs().max())


def _segmenter(runtime: str) -> SeamSegmenter:
    det = build_segmenter(architecture="mobilenet_v3_fpn_cpu")
    return SeamSegmenter(det, _refiner(), RefinerConfig(base_channels=8), {"runtime": runtime})


def test_runtime_choice() -> None:
    from models.seam.onnx_runtime import OnnxRefiner

    assert isinstance(_segmenter("auto").refiner_runner(), OnnxRefiner)
    assert isinstance(_segmenter("onnx").refiner_runner(), OnnxRefiner)
    seg = _segmenter("torch")
    assert seg.refiner_runner() is seg.refiner
    with pytest.raises(InputError, match=r"inference\.runtime"):
        _segmenter("tensorrt").refiner_runner()


def test_refined_masks_agree_between_runtimes() -> None:
    from models.seam.refine import refine_mask

    rng = np.random.default_rng(0)
    image = rng.integers(0, 255, (240, 320, 3), dtype=np.uint8)
    image[110:122, 20:300] = 250  # a bright strip for the refiner to look along
    rough = np.zeros((240, 320), bool)
    rough[112:120, 40:280] = True
    seg = _segmenter("onnx")
    cfg = seg.refiner_cfg
    a, pa = refine_mask(seg.refiner_runner(), image, rough, cfg)
    b, pb = refine_mask(seg.refiner, image, rough, cfg)
    assert abs(pa - pb) < 1e-3
    assert np.mean(a != b) < 1e-3


def test_concurrent_crops_come_back_in_order_as_one_after_another() -> None:
    from models.seam.onnx_runtime import OnnxRefiner

    runner = OnnxRefiner(_refiner(True, True, True), threads=2)
    xs = [torch.rand(1, 3, 96, n) * 255 for n in (304, 336, 376, 416, 120)]
    want = [runner(x) for x in xs]
    threads: set[str] = set()

    def run(net: Callable[[torch.Tensor], torch.Tensor], x: torch.Tensor) -> torch.Tensor:
        threads.add(threading.current_thread().name)
        return net(x)

    got = runner.concurrent(run, xs)
    assert all(t.startswith("refiner") for t in threads)  # on the pool, not the caller
    assert [g.shape for g in got] == [w.shape for w in want]
    assert all(torch.allclose(g, w, atol=1e-4) for g, w in zip(got, want, strict=True))


def test_a_multi_zoom_refine_is_the_same_run_concurrently() -> None:
    """The last pass's zooms (and the first pass's axis candidates) run side by side on two
    threads: the same mask and probability as one by one."""
    from models.seam.onnx_runtime import OnnxRefiner
    from models.seam.refine import box_axes, refine_mask

    rng = np.random.default_rng(1)
    image = rng.integers(0, 255, (240, 320, 3), dtype=np.uint8)
    cv2.line(image, (30, 200), (290, 60), (250, 250, 250), 9)
    rough = np.zeros((240, 320), np.uint8)
    cv2.line(rough, (60, 184), (260, 76), 1, 7)
    net = _refiner(True, True, True)
    cfg = RefinerConfig(base_channels=8, threshold=0.3)
    kw = dict(
        cfg=cfg,
        candidates=box_axes((30.0, 60.0, 290.0, 200.0)),
        last_pass_scales=(0.8, 0.72, 0.65, 0.58),
    )
    one_by_one, p1 = refine_mask(OnnxRefiner(net, threads=1), image, rough.astype(bool), **kw)
    side_runner = OnnxRefiner(net, threads=2)
    side_by_side, p2 = refine_mask(side_runner, image, rough.astype(bool), **kw)
    assert side_runner._single is not None  # the crops did go side by side
    assert one_by_one.any()
    assert abs(p1 - p2) < 1e-5 and np.mean(one_by_one != side_by_side) < 1e-4


def test_onnx_backbone_matches_torch() -> None:
    from models.seam.onnx_runtime import OnnxBackbone

    torch.manual_seed(0)
    backbone = build_segmenter(architecture="mobilenet_v3_fpn_cpu").backbone.eval()
    runner = OnnxBackbone(backbone, threads=1)
    x = torch.rand(1, 3, 224, 320)
    with torch.no_grad():
        want = backbone(x)
    got = runner(x)
    assert list(got) == list(want)
    for k in want:
        assert torch.allclose(got[k], want[k], atol=1e-4, rtol=1e-4), k


def test_shipped_model_detects_the_same_with_both_runtimes() -> None:
    """The whole detector stage (backbone in ORT, heads in torch) against torch alone."""
    from models.seam.infer import DEFAULT_WEIGHTS

    if not DEFAULT_WEIGHTS.is_file():
        pytest.skip("no shipped weights")
    image = np.full((480, 640, 3), 150, np.uint8)
    cv2.line(image, (120, 420), (520, 80), (245, 245, 245), 12)
    image = cv2.GaussianBlur(image, (5, 5), 1.0)
    results = []
    for runtime in ("torch", "onnx"):
        seg = SeamSegmenter.load()
        seg.inference["runtime"] = runtime
        results.append(seg.rough(image))
    (a, b) = results
    assert len(a) == len(b) and len(a) > 0
    for (ma, sa, ba), (mb, sb, bb) in zip(a, b, strict=True):
        assert abs(sa - sb) < 1e-3
        assert np.allclose(ba, bb, atol=0.05)
        assert np.mean(ma != mb) < 1e-3


def test_threads_go_to_onnx_runtime_and_its_pool_does_not_spin() -> None:
    """``use_threads``: ORT's sessions get the cores, torch keeps one, and ORT's threads wait
    passively (spinning took the core from the torch ops between runs: 158 against 102-107 ms
    an image)."""
    before = torch.get_num_threads()
    try:
        seg = _segmenter("auto")
        seg.refiner_runner()  # built before: use_threads must rebuild it
        seg.use_threads(2)
        assert torch.get_num_threads() == 1
        for runner in (seg.refiner_runner(), seg.backbone_runner()):
            opts = runner.model.session.get_session_options()
            assert opts.intra_op_num_threads == 2
            assert opts.get_session_config_entry("session.intra_op.allow_spinning") == "0"
        torch_only = _segmenter("torch")
        torch_only.use_threads(2)
        assert torch.get_num_threads() == 2
    finally:
        torch.set_num_threads(before)


def _crops(n: int = 24) -> np.ndarray:
    rng = np.random.default_rng(1)
    crops = rng.integers(60, 200, (n, 96, 128, 3), dtype=np.uint8)
    crops[:, 40:56] = 240  # a bright strip across, like a seam along the crop
    return crops


@pytest.mark.parametrize("grown", GROWN)
def test_int8_refiner_follows_float32(grown: tuple[bool, bool, bool, bool]) -> None:
    """The int8 export, calibrated on crops, gives the float32 refiner's masks on them."""
    from models.seam.onnx_runtime import OnnxRefiner, quantize_refiner

    net = _refiner(*grown)
    crops = _crops()
    int8 = OnnxRefiner(net, threads=1, int8=quantize_refiner(net, crops))
    assert int8.int8
    x = torch.from_numpy(crops[:8].transpose(0, 3, 1, 2).astype(np.float32))
    with torch.no_grad():
        want = net(x)
    got = int8(x)
    assert got.shape == want.shape
    assert float(((got > 0) == (want > 0)).float().mean()) > 0.97
    assert float(torch.corrcoef(torch.stack([got.flatten(), want.flatten()]))[0, 1]) > 0.98


def test_a_stored_int8_refiner_runs_only_with_its_own_weights(
    tiny_run: Path, tmp_path: Path
) -> None:
    from models.seam.export import add_int8_refiner

    weights = add_int8_refiner(tiny_run / "model.pt", _crops(8), tmp_path / "int8.pt")
    seg = SeamSegmenter.load(weights)
    assert seg.refiner_runner().int8  # read back with weights_only=True
    off = SeamSegmenter.load(weights)
    off.inference["refiner_int8"] = False
    assert not off.refiner_runner().int8
    changed = SeamSegmenter.load(weights)
    with torch.no_grad():
        next(changed.refiner.parameters()).add_(0.1)
    assert not changed.refiner_runner().int8  # it was made from other weights: float32
    from models.seam.export import export_weights

    plain = export_weights(tiny_run / "checkpoint.pt", tmp_path / "plain.pt")
    assert not SeamSegmenter.load(plain).refiner_runner().int8  # none stored: float32
