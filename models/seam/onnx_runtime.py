"""The segmenter's convolutional parts run by ONNX Runtime on the CPU.

Why: the refiner (a small U-Net run on one long crop at a time) and the detector's backbone
(MobileNetV3 + FPN) are most of the per-image time, and ONNX Runtime's fused CPU kernels run
them 2-3x faster than eager PyTorch on this machine's two cores (one thread, CPU time:
refiner ~45 % less per image, backbone 28 → 10 ms). The RPN and RoI heads stay in torch
(dynamic box counts; little time). Each model is exported in memory from the loaded torch
weights, so any checkpoint (shipped or fine-tuned) gets it; the outputs match torch's to float
precision (tests/models/seam/test_onnx_runtime.py).
"""

from __future__ import annotations

import io
import warnings
from collections import OrderedDict

import numpy as np
import torch
from torch import nn


class OnnxModel:
    """A module with one image-like input [B, C, H, W] (any B, H, W) as an ORT session."""

    def __init__(self, net: nn.Module, example: torch.Tensor, threads: int | None = None) -> None:
        import onnxruntime as ort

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
        opts = ort.SessionOptions()
        opts.intra_op_num_threads = int(threads or torch.get_num_threads())
        opts.inter_op_num_threads = 1
        # ORT's pool busy-waits after each run by default, taking the second core from the
        # torch ops (RPN, RoI heads) that follow: 2 threads ran 158 ms an image spinning and
        # 102-107 ms passive (test set seed 303, 1 torch thread; 1 ORT thread: 117-147 ms)
        opts.add_session_config_entry("session.intra_op.allow_spinning", "0")
        opts.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
        self.session = ort.InferenceSession(
            buf.getvalue(), opts, providers=["CPUExecutionProvider"]
        )

    def run(self, x: torch.Tensor) -> list[torch.Tensor]:
        feed = np.ascontiguousarray(x.detach().cpu().numpy(), dtype=np.float32)
        return [torch.from_numpy(o) for o in self.session.run(None, {"x": feed})]


class OnnxRefiner:
    """Callable like the torch refiner: float32 [B, 3, H, W] (0..255 BGR) → logits [B, 1, H, W]."""

    def __init__(self, net: nn.Module, threads: int | None = None) -> None:
        self.model = OnnxModel(net, torch.zeros(1, 3, 96, 128), threads)

    def __call__(self, x: torch.Tensor) -> torch.Tensor:
        return self.model.run(x)[0]


class OnnxBackbone:
    """Callable like a torchvision detection backbone: [B, 3, H, W] → OrderedDict of features."""

    def __init__(self, backbone: nn.Module, threads: int | None = None) -> None:
        example = torch.zeros(1, 3, 192, 256)
        with torch.no_grad():
            self.keys = list(backbone.eval()(example).keys())
        self.model = OnnxModel(backbone, example, threads)

    def __call__(self, x: torch.Tensor) -> OrderedDict[str, torch.Tensor]:
        return OrderedDict(zip(self.keys, self.model.run(x), strict=True))
