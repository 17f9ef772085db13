"""Fixtures: tiny strip data sets and a tiny trained-for-two-steps model."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

import models.seam  # noqa: F401  (OMP_WAIT_POLICY before torch; see models/seam/__init__.py)
from tests.models.seam.strips import make_strip_set

# Small detector input so a forward/backward pass takes well under a second.
TINY_DETECTOR = {"min_size": 120, "max_size": 160}
TINY_INFERENCE = {"detector_max_side": 160, "max_refine": 1}


@pytest.fixture(autouse=True)
def _two_threads() -> None:
    torch.set_num_threads(2)


@pytest.fixture(scope="session")
def strip_set(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return make_strip_set(tmp_path_factory.mktemp("strips") / "set", n=6, seed=3)


@pytest.fixture(scope="session")
def tiny_run(tmp_path_factory: pytest.TempPathFactory, strip_set: Path) -> Path:
    """A run directory trained for 2 steps per stage (model.pt, checkpoint.pt, metrics.json)."""
    from models.seam.train import TrainConfig, train

    out = tmp_path_factory.mktemp("run") / "r"
    cfg = TrainConfig(
        max_steps=2, batch_size=2, refiner_batch=2, detector=TINY_DETECTOR, inference=TINY_INFERENCE
    )
    train(strip_set, out, val=strip_set, config=cfg, minutes=5, device="cpu", progress=False)
    return out
