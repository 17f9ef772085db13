"""The shipped seam model is the file its manifest describes, small, and safe to load."""

from __future__ import annotations

import hashlib
import json

import pytest
import torch

from models.seam.infer import DEFAULT_WEIGHTS, SeamSegmenter

pytestmark = pytest.mark.skipif(
    not DEFAULT_WEIGHTS.is_file(), reason="models/weights/seam.pt not trained yet"
)


def test_manifest_names_the_shipped_file() -> None:
    manifest = json.loads(DEFAULT_WEIGHTS.with_suffix(".json").read_text())
    data = DEFAULT_WEIGHTS.read_bytes()
    assert hashlib.sha256(data).hexdigest() == manifest["sha256"]
    assert len(data) == manifest["bytes"] <= 25 * 2**20
    ckpt = torch.load(DEFAULT_WEIGHTS, weights_only=True, map_location="cpu")
    assert ckpt["config"]["inference"]["score_threshold"] == pytest.approx(
        manifest["score_threshold"]
    )
    # every refiner option the file was trained with is one this code knows
    seg = SeamSegmenter.load(DEFAULT_WEIGHTS)
    assert seg.refiner is not None
    assert seg.refiner_cfg.to_dict().keys() >= ckpt["config"].get("refiner", {}).keys()
