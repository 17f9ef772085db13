"""The bead PointNet: per-point segmentation from local features plus one global feature.

PointNet (Qi et al. 2017) segmentation layout, kept small for the CPU: a shared per-point MLP
gives local features, a max over all points gives a global feature that carries the cloud's
context (how high its bead stands, how noisy it is), and a per-point head reads both.

Tensor contract: ``forward(x)`` takes ``x`` FloatTensor[B, F, P] (features first, as Conv1d
wants) and returns logits FloatTensor[B, 2, P] (class 1 = bead). The max is over whatever P
comes, so a model trained on 8,192-point subsets labels a whole 100,000-point cloud at once.
"""

from __future__ import annotations

import itertools
from typing import Any

import torch
from torch import nn

from models.bead.features import N_FEATURES


def _mlp(sizes: list[int]) -> nn.Sequential:
    layers: list[nn.Module] = []
    for a, b in itertools.pairwise(sizes):
        layers += [nn.Conv1d(a, b, 1, bias=False), nn.BatchNorm1d(b), nn.ReLU(inplace=True)]
    return nn.Sequential(*layers)


class BeadPointNet(nn.Module):
    def __init__(
        self, *, in_features: int = N_FEATURES, local: int = 64, global_: int = 256
    ) -> None:
        super().__init__()
        self.config = {"in_features": in_features, "local": local, "global_": global_}
        self.local = _mlp([in_features, local, local])
        self.glob = _mlp([local, 128, global_])
        self.head = nn.Sequential(
            _mlp([local + global_, 128, 64]), nn.Dropout(0.1), nn.Conv1d(64, 2, 1)
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        f = self.local(x)
        g = self.glob(f).amax(dim=2, keepdim=True)
        return self.head(torch.cat([f, g.expand(-1, -1, f.shape[2])], dim=1))


def build_bead_pointnet(**kwargs: Any) -> BeadPointNet:
    """Keyword-only builder; any size left out gets the shipped default."""
    return BeadPointNet(**kwargs)


def save_weights(model: BeadPointNet, path: str) -> None:
    """A plain dict of tensors plus the config as tensors-free metadata: loads weights_only."""
    from app.io_utils import atomic_write

    state = {"state_dict": model.state_dict(), "config": dict(model.config)}
    atomic_write(path, lambda tmp: torch.save(state, tmp))


def load_weights(path: str) -> BeadPointNet:
    from app.errors import InputError

    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except FileNotFoundError:
        raise InputError(f"{path}: bead model weights not found") from None
    except Exception as exc:  # a truncated or foreign file
        raise InputError(
            f"{path}: expected bead PointNet weights, could not load ({exc})"
        ) from None
    if not isinstance(state, dict) or "state_dict" not in state:
        raise InputError(f"{path}: expected a dict with 'state_dict' and 'config'")
    model = BeadPointNet(**state.get("config", {}))
    model.load_state_dict(state["state_dict"])
    model.eval()
    return model
