"""The held-out wrist renderer: valid COCO, truth consistent, and kept out of training."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from app.errors import InputError
from bench.heldout_wrist import HEIGHT, WIDTH, heldout_sample, write_heldout_set
from models.seam.data import load_dataset

ROOT = Path(__file__).resolve().parents[2]


def _first(seed: int, negative: bool) -> int:
    return next(k for k in range(200) if heldout_sample(seed, k)[2]["negative"] == negative)


def test_set_loads_and_matches_the_drawn_masks(tmp_path: Path) -> None:
    write_heldout_set(tmp_path, n=4, seed=2)
    coco = json.loads((tmp_path / "annotations.json").read_text())
    assert len(coco["images"]) == 4 and [c["name"] for c in coco["categories"]] == ["seam"]
    ds = load_dataset(tmp_path)
    for k, s in enumerate(ds.samples):
        image, mask, rec = heldout_sample(2, k)
        assert image.shape == (HEIGHT, WIDTH, 3)
        assert 1 / 4.8 <= rec["mm_per_px"] <= 1 / 3.2
        if rec["negative"]:
            assert len(s.masks()) == 0
        else:
            assert np.array_equal(s.masks()[0].astype(bool), mask)


def test_truth_centerline_runs_inside_a_strip_2_to_5_mm_wide() -> None:
    for seed in (3, 4, 5):
        _, mask, rec = heldout_sample(seed, _first(seed, negative=False))
        uv = np.round(np.asarray(rec["centerline_px"])).astype(int)
        assert mask[uv[:, 1], uv[:, 0]].mean() > 0.95
        width_px = mask.sum() / np.hypot(*np.ptp(uv, axis=0))
        assert 1.5 / rec["mm_per_px"] < width_px < 6.5 / rec["mm_per_px"]
        assert rec["flash_look"] in ("paint", "bead")


def test_negative_shows_no_flash_and_draws_are_seeded() -> None:
    image, mask, rec = heldout_sample(3, _first(3, negative=True))
    assert not mask.any() and rec["flash_look"] == "none" and image.std() > 5
    assert np.array_equal(heldout_sample(7, 1)[0], heldout_sample(7, 1)[0])
    assert not np.array_equal(heldout_sample(7, 1)[0], heldout_sample(7, 2)[0])
    with pytest.raises(InputError, match="n: expected a positive count"):
        write_heldout_set("/nonexistent/never", n=0, seed=1)


def test_no_training_code_or_recipe_uses_the_held_out_renderer() -> None:
    # its figure means something only while no model has seen its images
    for folder in ("models", "datasets", "configs", "app"):
        for path in (ROOT / folder).rglob("*"):
            if path.suffix in (".py", ".yaml", ".yml"):
                assert "heldout_wrist" not in path.read_text(), path
