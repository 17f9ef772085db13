"""The shipped bead PointNet run with numpy: no torch import on the command line's path.

Why our own: importing torch costs 1.8-2.8 s on this CPU, more than half of a cold
``seampath bead plan`` (measured), while inference is eight 1×1 convolutions — matrix
products — a max-pool and BatchNorm in eval mode, which fold into those products. The
weights file is read without torch: ``torch.save`` writes a zip holding a pickle whose
tensors point at raw little-endian storages beside it; a restricted unpickler rebuilds them
as numpy arrays and refuses every other class (as ``torch.load(weights_only=True)`` does).

The layer layout is ``models.bead.build.BeadPointNet`` (local MLP, global MLP + max over the
points, head on [local, global]); ``tests/app/bead/test_pointnet_numpy.py`` checks the
logits against the torch model.
"""

from __future__ import annotations

import pickle
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from app.errors import InputError

F32 = NDArray[np.float32]

BN_EPS = 1e-5  # torch.nn.BatchNorm1d default

_DTYPES = {
    "FloatStorage": np.float32,
    "DoubleStorage": np.float64,
    "HalfStorage": np.float16,
    "LongStorage": np.int64,
    "IntStorage": np.int32,
    "ShortStorage": np.int16,
    "CharStorage": np.int8,
    "ByteStorage": np.uint8,
    "BoolStorage": np.bool_,
}


def _rebuild_tensor(storage: Any, offset: int, size: Any, stride: Any, *_: Any) -> NDArray[Any]:
    itemsize = storage.dtype.itemsize
    if len(size) == 0:
        return np.array(storage[offset : offset + 1].reshape(()))
    view = np.lib.stride_tricks.as_strided(
        storage[offset:], shape=tuple(size), strides=tuple(s * itemsize for s in stride)
    )
    return np.array(view)


class _Unpickler(pickle.Unpickler):
    def __init__(self, fh: Any, archive: zipfile.ZipFile, prefix: str) -> None:
        super().__init__(fh)
        self._zip, self._prefix = archive, prefix

    def find_class(self, module: str, name: str) -> Any:
        if module == "torch._utils" and name == "_rebuild_tensor_v2":
            return _rebuild_tensor
        if module == "torch" and name in _DTYPES:
            return name
        if module == "collections" and name == "OrderedDict":
            import collections

            return collections.OrderedDict
        raise pickle.UnpicklingError(f"{module}.{name} is not allowed in bead weights")

    def persistent_load(self, pid: Any) -> NDArray[Any]:
        # ('storage', storage_type, key, location, numel)
        _, kind, key, _, numel = pid
        dtype = _DTYPES[kind if isinstance(kind, str) else str(kind)]
        raw = self._zip.read(f"{self._prefix}data/{key}")
        return np.frombuffer(raw, dtype=np.dtype(dtype).newbyteorder("<"), count=int(numel))


def read_torch_state(path: str | Path) -> dict[str, Any]:
    """The dict saved by ``models.bead.build.save_weights``, tensors as numpy arrays."""
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{p}: bead model weights not found")
    try:
        with zipfile.ZipFile(p) as archive:
            pkl = next(n for n in archive.namelist() if n.endswith("data.pkl"))
            prefix = pkl[: -len("data.pkl")]
            order = (
                archive.read(prefix + "byteorder").decode()
                if (prefix + "byteorder" in archive.namelist())
                else "little"
            )
            if order.strip() != "little":
                raise InputError(f"{p}: expected little-endian weights, got {order!r}")
            with archive.open(pkl) as fh:
                state = _Unpickler(fh, archive, prefix).load()
    except (zipfile.BadZipFile, StopIteration, pickle.UnpicklingError, KeyError) as exc:
        raise InputError(f"{p}: expected bead PointNet weights, could not load ({exc})") from None
    if not isinstance(state, dict) or "state_dict" not in state:
        raise InputError(f"{p}: expected a dict with 'state_dict' and 'config'")
    return state


@dataclass(frozen=True)
class _Layer:
    weight: F32  # (out, in), BatchNorm folded in
    bias: F32  # (out,)
    relu: bool


def _conv_bn(sd: dict[str, Any], conv: str, bn: str) -> _Layer:
    w = np.asarray(sd[f"{conv}.weight"], np.float64)[:, :, 0]
    scale = np.asarray(sd[f"{bn}.weight"], np.float64) / np.sqrt(
        np.asarray(sd[f"{bn}.running_var"], np.float64) + BN_EPS
    )
    shift = np.asarray(sd[f"{bn}.bias"], np.float64) - scale * np.asarray(
        sd[f"{bn}.running_mean"], np.float64
    )
    return _Layer((w * scale[:, None]).astype(np.float32), shift.astype(np.float32), True)


@dataclass(frozen=True)
class NumpyBeadPointNet:
    """Eval-mode BeadPointNet: ``logits(x)`` for x (B, F, P) float32 -> (B, 2, P)."""

    local: tuple[_Layer, ...]
    glob: tuple[_Layer, ...]
    head: tuple[_Layer, ...]

    @staticmethod
    def from_state(state: dict[str, Any]) -> NumpyBeadPointNet:
        sd = state["state_dict"]
        try:
            local = (_conv_bn(sd, "local.0", "local.1"), _conv_bn(sd, "local.3", "local.4"))
            glob = (_conv_bn(sd, "glob.0", "glob.1"), _conv_bn(sd, "glob.3", "glob.4"))
            last = _Layer(
                np.asarray(sd["head.2.weight"], np.float32)[:, :, 0],
                np.asarray(sd["head.2.bias"], np.float32),
                False,
            )
            head = (
                _conv_bn(sd, "head.0.0", "head.0.1"),
                _conv_bn(sd, "head.0.3", "head.0.4"),
                last,
            )
        except KeyError as exc:
            raise InputError(
                f"bead weights: expected the BeadPointNet layers, missing {exc}"
            ) from None
        return NumpyBeadPointNet(local, glob, head)

    @staticmethod
    def load(path: str | Path) -> NumpyBeadPointNet:
        return NumpyBeadPointNet.from_state(read_torch_state(path))

    @staticmethod
    def _run(layers: tuple[_Layer, ...], x: F32) -> F32:
        for layer in layers:
            x = layer.weight @ x
            x += layer.bias[:, None]
            if layer.relu:
                np.maximum(x, 0, out=x)
        return x

    def logits(self, x: F32) -> F32:
        """x (B, F, P) -> logits (B, 2, P); the max-pool is over each subset's P points.

        The subsets are laid side by side as one (F, B·P) matrix, so each layer is one matrix
        product; the head's first layer is split into its local and global columns, so the
        global feature is multiplied once per subset instead of once per point.
        """
        b, nf, p = x.shape
        flat = np.ascontiguousarray(np.asarray(x, np.float32).transpose(1, 0, 2).reshape(nf, b * p))
        f = self._run(self.local, flat)
        g = self._run(self.glob, f).reshape(-1, b, p).max(axis=2)  # (G, B)
        first = self.head[0]
        nl = f.shape[0]
        h = first.weight[:, :nl] @ f
        h += np.repeat(first.weight[:, nl:] @ g + first.bias[:, None], p, axis=1)
        np.maximum(h, 0, out=h)
        out = self._run(self.head[1:], h)
        return np.ascontiguousarray(out.reshape(-1, b, p).transpose(1, 0, 2))

    def __call__(self, x: F32) -> F32:
        return self.logits(x)


def predict_labels(
    features: NDArray[np.float32], model: NumpyBeadPointNet, seed: int = 0
) -> NDArray[np.uint8]:
    """``models.bead.infer.predict_features`` with numpy: the same random 4,096-point subsets
    (same seed, same order), so the labels equal the torch path's up to float rounding."""
    from models.bead.infer import CHUNK

    n = len(features)
    order = np.random.default_rng(seed).permutation(n)
    n_chunks = max(1, int(np.ceil(n / CHUNK)))
    pad = n_chunks * CHUNK - n
    idx = np.concatenate([order, order[:pad]]) if pad else order
    x = np.ascontiguousarray(features[idx].reshape(n_chunks, CHUNK, -1).transpose(0, 2, 1))
    pred = model(x.astype(np.float32)).argmax(1).reshape(-1)
    labels = np.zeros(n, dtype=np.uint8)
    labels[order] = pred[:n]
    return labels


def segment_points(
    points: NDArray[np.float64], weights: str, method: str = "pointnet"
) -> tuple[NDArray[np.uint8], Any, str]:
    """``models.bead.infer.segment_points`` without torch: labels, features, segmenter used."""
    from models.bead.features import compute_features
    from models.bead.infer import fallback_needed

    pf = compute_features(points)
    if method == "classical":
        return pf.classical.copy(), pf, "classical"
    model = NumpyBeadPointNet.load(weights)
    labels = predict_labels(pf.features, model)
    labels[pf.geometry.outlier] = 0  # as models.bead.infer.pointnet_labels
    if fallback_needed(labels, pf.classical):
        return pf.classical.copy(), pf, "classical (fallback)"
    return labels, pf, "pointnet"
