"""The segmenter's convolutional parts run by ONNX Runtime on the CPU.

Why: the refiner (a small U-Net run on one long crop at a time) and the detector's backbone
(MobileNetV3 + FPN) are most of the per-image time, and ONNX Runtime's fused CPU kernels run
them 2-3x faster than eager PyTorch on this machine's two cores (one thread, CPU time:
refiner ~45 % less per image, backbone 28 → 10 ms). The RPN and RoI heads stay in torch
(dynamic box counts; little time). Each model is exported in memory from the loaded torch
weights, so any checkpoint (shipped or fine-tuned) gets it; the outputs match torch's to float
precision (tests/models/seam/test_onnx_runtime.py). A checkpoint may also carry an int8 export
of its refiner (``quantize_refiner``, tied to its weights by ``state_digest``), which runs
instead: about 20 % less time an image at the same AP (models/weights/seam.json).
"""

from __future__ import annotations

import hashlib
import io
import logging
import tempfile
import warnings
from collections import OrderedDict
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import TypeVar

import numpy as np
import torch
from torch import nn

T = TypeVar("T")
R = TypeVar("R")


def onnx_bytes(net: nn.Module, example: torch.Tensor) -> bytes:
    """``net`` (float32, eval) as an ONNX model with a dynamic [B, C, H, W] input ``x``."""
    net = net.float().eval()
    buf = io.BytesIO()
    with warnings.catch_warnings(), torch.no_grad():
        warnings.simplefilter("ignore")  # tracer warnings about shape-dependent Python ints
        torch.onnx.export(
            net,
            (example,),
            buf,
            input_names=["x"],
            dynamic_axes={"x": {0: "b", 2: "h", 3: "w"}},
            opset_version=17,
            dynamo=False,
        )
    return buf.getvalue()


class OnnxModel:
    """An ONNX model with one image-like input [B, C, H, W] (any B, H, W) as an ORT session."""

    def __init__(self, model: bytes, threads: int | None = None) -> None:
        import onnxruntime as ort

        opts = ort.SessionOptions()
        opts.intra_op_num_threads = int(threads or torch.get_num_threads())
        opts.inter_op_num_threads = 1
        # ORT's pool busy-waits after each run by default, taking the second core from the
        # torch ops (RPN, RoI heads) that follow: 2 threads ran 158 ms an image spinning and
        # 102-107 ms passive (test set seed 303, 1 torch thread; 1 ORT thread: 117-147 ms)
        opts.add_session_config_entry("session.intra_op.allow_spinning", "0")
        opts.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
        self.session = ort.InferenceSession(model, opts, providers=["CPUExecutionProvider"])

    def run(self, x: torch.Tensor) -> list[torch.Tensor]:
        feed = np.ascontiguousarray(x.detach().cpu().numpy(), dtype=np.float32)
        return [torch.from_numpy(o) for o in self.session.run(None, {"x": feed})]


REFINER_EXAMPLE = (1, 3, 96, 128)


def state_digest(net: nn.Module) -> str:
    """sha256 of a module's weights as loaded (float32): ties an int8 export to its weights."""
    h = hashlib.sha256()
    for k, v in net.state_dict().items():
        h.update(k.encode())
        h.update(np.ascontiguousarray(v.detach().float().cpu().numpy()).tobytes())
    return h.hexdigest()


def quantize_refiner(net: nn.Module, crops: np.ndarray) -> bytes:
    """The refiner as an int8 ONNX model (QDQ, weights per channel), its activations' ranges
    calibrated on ``crops`` (uint8 [N, H, W, 3] BGR, training-like crops along seams and lines).

    Why: int8 convolutions on this CPU (AVX-512 VNNI) run the refiner in about half the time of
    float32, and the refiner is most of the per-image time. Static (calibrated) quantization,
    because dynamic quantization of convolutions measured only ~20 % faster.
    """
    from onnxruntime.quantization import (
        CalibrationDataReader,
        QuantFormat,
        QuantType,
        quantize_static,
    )

    class _Crops(CalibrationDataReader):
        def __init__(self) -> None:
            self.it = iter(crops)

        def get_next(self) -> dict[str, np.ndarray] | None:
            c = next(self.it, None)
            if c is None:
                return None
            return {"x": np.ascontiguousarray(c.transpose(2, 0, 1)[None], dtype=np.float32)}

    with tempfile.TemporaryDirectory() as tmp:
        src, dst = Path(tmp) / "refiner.onnx", Path(tmp) / "refiner_int8.onnx"
        src.write_bytes(onnx_bytes(net, torch.zeros(REFINER_EXAMPLE)))
        root, level = logging.getLogger(), logging.getLogger().level
        root.setLevel(logging.ERROR)  # its advice to pre-process the model, on every call
        try:
            quantize_static(
                src,
                dst,
                _Crops(),
                quant_format=QuantFormat.QDQ,
                per_channel=True,
                activation_type=QuantType.QUInt8,
                weight_type=QuantType.QInt8,
            )
        finally:
            root.setLevel(level)
        return dst.read_bytes()


class OnnxRefiner:
    """Callable like the torch refiner: float32 [B, 3, H, W] (0..255 BGR) → logits [B, 1, H, W].
    ``int8``: a quantized export of the same weights (quantize_refiner) to run instead.

    ``concurrent`` runs independent crops (the last pass's zooms, the first pass's candidate
    axes) one per thread instead of one after another on all threads. Why: a 96-row crop is too
    small for two threads to share well; on this machine four last-pass crops took ~57 ms on one
    2-thread session and 44-54 ms on two threads of a 1-thread session (ORT runs a 1-thread
    session on the caller's thread, so concurrent runs do not contend for a pool), and a whole
    image 8-14 % less (the held-out renderer's and the bench's images, same masks)."""

    def __init__(
        self, net: nn.Module, threads: int | None = None, int8: bytes | None = None
    ) -> None:
        self._bytes = int8 if int8 is not None else onnx_bytes(net, torch.zeros(REFINER_EXAMPLE))
        self.threads = int(threads or torch.get_num_threads())
        self.model = OnnxModel(self._bytes, self.threads)
        self.int8 = int8 is not None
        self._single: OnnxModel | None = None
        self._pool: ThreadPoolExecutor | None = None

    def __call__(self, x: torch.Tensor) -> torch.Tensor:
        return self.model.run(x)[0]

    def concurrent(
        self, fn: Callable[[Callable[[torch.Tensor], torch.Tensor], T], R], items: list[T]
    ) -> list[R]:
        """``[fn(net, item) for item in items]``, the items spread over ``threads`` threads,
        each ``net`` a 1-thread session; in order, and the same results as one after another."""
        if self.threads < 2 or len(items) < 2:
            return [fn(self, item) for item in items]
        if self._single is None:
            self._single = OnnxModel(self._bytes, 1)
            self._pool = ThreadPoolExecutor(self.threads, thread_name_prefix="refiner")
        single = self._single
        assert self._pool is not None

        def net(x: torch.Tensor) -> torch.Tensor:
            return single.run(x)[0]

        return list(self._pool.map(lambda item: fn(net, item), items))


class OnnxBackbone:
    """Callable like a torchvision detection backbone: [B, 3, H, W] → OrderedDict of features."""

    def __init__(self, backbone: nn.Module, threads: int | None = None) -> None:
        example = torch.zeros(1, 3, 192, 256)
        with torch.no_grad():
            self.keys = list(backbone.eval()(example).keys())
        self.model = OnnxModel(onnx_bytes(backbone, example), threads)

    def __call__(self, x: torch.Tensor) -> OrderedDict[str, torch.Tensor]:
        return OrderedDict(zip(self.keys, self.model.run(x), strict=True))
