"""The bead PointNet: shapes, weights that load with weights_only, a few training steps."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from models.bead.build import build_bead_pointnet, load_weights, save_weights
from models.bead.evaluate import label_metrics
from models.bead.features import N_FEATURES, compute_features

WEIGHTS = Path(__file__).resolve().parents[3] / "models" / "weights" / "bead.pt"


def test_forward_shape_any_point_count() -> None:
    model = build_bead_pointnet().eval()
    for p in (100, 3000):
        assert model(torch.zeros(2, N_FEATURES, p)).shape == (2, 2, p)


def test_weights_round_trip_weights_only(tmp_path: Path) -> None:
    model = build_bead_pointnet().eval()
    save_weights(model, str(tmp_path / "m.pt"))
    state = torch.load(tmp_path / "m.pt", weights_only=True)
    assert "state_dict" in state
    back = load_weights(str(tmp_path / "m.pt"))
    x = torch.randn(1, N_FEATURES, 500)
    torch.testing.assert_close(model(x), back(x))


def test_a_few_steps_lower_the_loss() -> None:
    from datasets.synthetic.bead_scene import make_bead_scene

    torch.set_num_threads(1)
    torch.manual_seed(0)
    scene = make_bead_scene(5, patch_mm=45)
    f = compute_features(scene.points).features
    pick = np.random.default_rng(0).choice(len(f), 2048, replace=False)
    x = torch.from_numpy(np.ascontiguousarray(f[pick].T))[None]
    y = torch.from_numpy(scene.labels[pick].astype(np.int64))[None]
    model = build_bead_pointnet()
    opt = torch.optim.Adam(model.parameters(), lr=3e-3)
    losses = []
    for _ in range(25):
        loss = torch.nn.functional.cross_entropy(model(x), y)
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(float(loss))
    assert losses[-1] < 0.5 * losses[0]


def test_label_metrics() -> None:
    t = np.array([0, 0, 1, 1], dtype=np.uint8)
    m = label_metrics(np.array([0, 1, 1, 1], dtype=np.uint8), t)
    assert m["accuracy"] == 0.75 and m["iou_bead"] == pytest.approx(2 / 3)


@pytest.mark.skipif(not WEIGHTS.is_file(), reason="models/weights/bead.pt not trained yet")
def test_shipped_weights_and_manifest() -> None:
    import hashlib

    manifest = json.loads(WEIGHTS.with_suffix(".json").read_text())
    assert hashlib.sha256(WEIGHTS.read_bytes()).hexdigest() == manifest["sha256"]
    assert WEIGHTS.stat().st_size <= 10 * 2**20
    load_weights(str(WEIGHTS))
    assert manifest["metrics_val"]["pointnet_accuracy"] > 0.97
