"""Checkpoint files: written atomically, read with ``weights_only=True``, checked on load.

A checkpoint is a dict::

    {"format": "seampath.seam/1", "architecture": str, "config": dict (plain JSON types),
     "model": detector state dict, "refiner": refiner state dict,
     "train": {...optimizer / scheduler / step / stage, only in training checkpoints}}

Shipped weights drop ``train`` and store floating tensors as float16 (half the size; they are
cast back to float32 on load).
"""

from __future__ import annotations

import os
import pickle
import zipfile
from pathlib import Path
from typing import Any

import torch
from torch import nn

from app.errors import InputError
from app.io_utils import atomic_write

FORMAT = "seampath.seam/1"


def save_checkpoint(path: str | os.PathLike[str], payload: dict[str, Any]) -> Path:
    """Write ``payload`` to ``path`` atomically: a kill mid-write leaves the old file intact."""

    def _write(tmp: Path) -> None:
        with open(tmp, "wb") as fh:
            torch.save(payload, fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o644)  # mkstemp makes 0600; weights are meant to be shared

    return atomic_write(path, _write)


def half_state(state: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    """float32 tensors → float16 (for shipping); integer buffers (BN counters) unchanged."""
    return {k: (v.half() if v.is_floating_point() else v) for k, v in state.items()}


def load_checkpoint(
    path: str | os.PathLike[str], *, architecture: str | None = None
) -> dict[str, Any]:
    """Read a checkpoint; InputError if missing, truncated, not ours or of another architecture.

    A plain state dict (no ``format`` key) is accepted and wrapped as ``{"model": state}``; its
    keys are then checked against the model when loaded.
    """
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{p}: weights file not found")
    try:
        data = torch.load(p, map_location="cpu", weights_only=True)
    except (RuntimeError, EOFError, zipfile.BadZipFile, pickle.UnpicklingError, OSError) as exc:
        first = str(exc).splitlines()[0][:120] if str(exc) else type(exc).__name__
        raise InputError(
            f"{p}: expected a torch checkpoint, could not read it (truncated or corrupt: {first})"
        ) from None
    if not isinstance(data, dict):
        raise InputError(f"{p}: expected a checkpoint dict, got {type(data).__name__}")
    if "format" not in data:
        if all(isinstance(v, torch.Tensor) for v in data.values()):
            return {"format": None, "architecture": None, "config": {}, "model": data}
        raise InputError(
            f"{p}: expected a seampath checkpoint (key 'format'), got keys {list(data)[:5]}"
        )
    if data["format"] != FORMAT:
        raise InputError(f"{p}: format: expected {FORMAT!r}, got {data['format']!r}")
    found = data.get("architecture")
    if architecture is not None and found != architecture:
        raise InputError(f"{p}: architecture: expected {architecture!r}, got {found!r}")
    for key in ("model", "config"):
        if key not in data:
            raise InputError(f"{p}: expected key {key!r} in the checkpoint, it is missing")
    return data


def load_state_checked(
    module: nn.Module,
    state: dict[str, torch.Tensor],
    path: str | os.PathLike[str],
    what: str,
    *,
    may_lack: tuple[str, ...] = (),
) -> None:
    """``load_state_dict`` with shape/key mismatches turned into one-line InputErrors.
    ``may_lack``: prefixes of the module's keys the file need not hold (parts a model grows
    when trained on from a file without them); those keep their initial values."""
    own = module.state_dict()
    missing = [k for k in own if k not in state and not (may_lack and k.startswith(may_lack))]
    unexpected = [k for k in state if k not in own]
    if missing or unexpected:
        sample = (missing or unexpected)[0]
        raise InputError(
            f"{path}: {what}: weights do not fit this architecture "
            f"({len(missing)} missing, {len(unexpected)} unexpected keys, e.g. {sample!r})"
        )
    for k, v in state.items():
        if tuple(v.shape) != tuple(own[k].shape):
            raise InputError(
                f"{path}: {what}.{k}: expected shape {tuple(own[k].shape)}, got {tuple(v.shape)}"
            )
    module.load_state_dict({k: v.to(own[k].dtype) for k, v in state.items()}, strict=not may_lack)
