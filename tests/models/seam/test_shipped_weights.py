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
    # the refiner is built as the file says it was trained (stage 10: with row context;
    # stage 12: with a full-resolution block; stage 13: with a windowed row context)
    seg = SeamSegmenter.load(DEFAULT_WEIGHTS)
    assert seg.refiner is not None
    stored = ckpt["config"].get("refiner", {})
    strip = stored.get("strip_context", False)
    assert (seg.refiner.strip4 is not None) == strip == seg.refiner_cfg.strip_context
    fine = stored.get("full_res_block", False)
    assert (seg.refiner.fine is not None) == fine == seg.refiner_cfg.full_res_block
    local = stored.get("local_context", False)
    assert (seg.refiner.local4 is not None) == local == seg.refiner_cfg.local_context
