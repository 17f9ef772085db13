"""The refiner run by ONNX Runtime on the CPU.

Why: the refiner is a small fully convolutional U-Net run on one long crop at a time; ONNX
Runtime's fused CPU kernels run it about 2x faster than eager PyTorch on this machine's two
cores (measured in tests/models/seam/test_onnx_refiner.py's parity check and bench_segment),
and the refiner is most of the per-image time after the detector. The model is exported in
memory from the loaded torch weights, so any checkpoint (shipped or fine-tuned) gets it, and the
output matches the torch module's to float precision.
"""

from __future__ import annotations

import io
import warnings

import numpy as np
import torch
from torch import nn


class OnnxRefiner:
    """Callable like the torch refiner: float32 tensor [B, 3, H, W] (0..255 BGR) → logits."""

    def __init__(self, net: nn.Module, threads: int | None = None) -> None:
        import onnxruntime as ort

        net = net.float().eval()
        buf = io.BytesIO()
        dummy = torch.zeros(1, 3, 96, 128)
        with warnings.catch_warnings(), torch.no_grad():
            warnings.simplefilter("ignore")
            torch.onnx.export(
                net,
                (dummy,),
                buf,
                input_names=["crop"],
                output_names=["logits"],
                dynamic_axes={"crop": {0: "b", 2: "h", 3: "w"}, "logits": {0: "b", 2: "h", 3: "w"}},
                opset_version=17,
                dynamo=False,
            )
        opts = ort.SessionOptions()
        opts.intra_op_num_threads = int(threads or torch.get_num_threads())
        opts.inter_op_num_threads = 1
        opts.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
        self.session = ort.InferenceSession(
            buf.getvalue(), opts, providers=["CPUExecutionProvider"]
        )

    def __call__(self, x: torch.Tensor) -> torch.Tensor:
        feed = np.ascontiguousarray(x.detach().cpu().numpy(), dtype=np.float32)
        (out,) = self.session.run(["logits"], {"crop": feed})
        return torch.from_numpy(out)
