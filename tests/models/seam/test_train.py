"""Training run artefacts, resume, atomic checkpoints, bad weights, non-finite loss."""

from __future__ import annotations

import csv
import shutil
from pathlib import Path
from typing import Any

import pytest
import torch

from app.errors import InputError
from models.seam.build import build_segmenter
from models.seam.checkpoint import load_checkpoint, save_checkpoint
from models.seam.infer import SeamSegmenter
from models.seam.train import NonFiniteLossError, TrainConfig, train
from tests.models.seam.conftest import TINY_DETECTOR, TINY_INFERENCE


def test_run_writes_everything(tiny_run: Path) -> None:
    for name in ("checkpoint.pt", "model.pt", "log.csv", "loss_curve.png", "metrics.json"):
        assert (tiny_run / name).is_file(), name
    with open(tiny_run / "log.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    stages = [r["stage"] for r in rows]
    assert sorted(stages) == ["detector"] * 2 + ["refiner"] * 2
    assert stages[0] == "detector" and stages[1] == "refiner"  # interleaved
    ckpt = load_checkpoint(tiny_run / "model.pt", architecture="mobilenet_v3_fpn_cpu")
    assert (
        "train" not in ckpt
        and ckpt["model"]["roi_heads.box_head.fc6.weight"].dtype == torch.float16
    )
    seg = SeamSegmenter.load(tiny_run / "model.pt")
    assert seg.inference["detector_max_side"] == 160
    assert seg.refiner_runner().int8  # model.pt carries an int8 refiner made from its weights


def test_resume_continues_steps(tiny_run: Path, strip_set: Path, tmp_path: Path) -> None:
    run = tmp_path / "r"
    shutil.copytree(tiny_run, run)
    cfg = TrainConfig(
        max_steps=3, batch_size=2, refiner_batch=2, detector=TINY_DETECTOR, inference=TINY_INFERENCE
    )
    # the first run stopped at 2 steps per stage; resuming with a cap of 3 trains one more each
    train(strip_set, run, config=cfg, minutes=5, device="cpu", resume=True, progress=False)
    steps = load_checkpoint(run / "checkpoint.pt")["train"]["step"]
    assert steps == {"detector": 3, "refiner": 3}


def test_interrupted_save_keeps_last_good(
    tiny_run: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = tmp_path / "checkpoint.pt"
    shutil.copy(tiny_run / "checkpoint.pt", path)
    before = path.read_bytes()

    def dies(obj: object, fh: object) -> None:
        fh.write(b"partial")  # type: ignore[attr-defined]
        raise KeyboardInterrupt  # a kill in the middle of writing

    monkeypatch.setattr(torch, "save", dies)
    with pytest.raises(KeyboardInterrupt):
        save_checkpoint(path, {"format": "x"})
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["checkpoint.pt"]  # no temp file left


def test_truncated_and_foreign_weights(tiny_run: Path, strip_set: Path, tmp_path: Path) -> None:
    cut = tmp_path / "cut.pt"
    cut.write_bytes((tiny_run / "model.pt").read_bytes()[:5000])
    with pytest.raises(InputError, match="truncated"):
        SeamSegmenter.load(cut)
    with pytest.raises(InputError, match="architecture"):
        load_checkpoint(tiny_run / "model.pt", architecture="resnet50_fpn_v2")
    foreign = tmp_path / "foreign.pt"
    torch.save(torch.nn.Linear(2, 2).state_dict(), foreign)
    with pytest.raises(InputError, match="do not fit"):
        build_segmenter(**TINY_DETECTOR, weights_path=foreign)
    with pytest.raises(InputError, match="architecture"):
        train(
            strip_set,
            tmp_path / "x",
            init=str(tiny_run / "model.pt"),
            config=TrainConfig(architecture="resnet50_fpn_v2"),
            minutes=1,
            progress=False,
        )


def _one_step_from(init: Path, data: Path, out: Path, **config: Any) -> dict[str, Any]:
    """One training step of each stage from ``init`` (what --init does), its metrics."""
    cfg = TrainConfig(max_steps=1, batch_size=2, refiner_batch=2, **config)
    return train(data, out, config=cfg, minutes=5, device="cpu", init=str(init), progress=False)


def test_fine_tune_from_init(tiny_run: Path, strip_set: Path, tmp_path: Path) -> None:
    metrics = _one_step_from(tiny_run / "model.pt", strip_set, tmp_path / "ft")
    assert metrics["train"]["init"].endswith("model.pt")
    assert metrics["train"]["backbone_frozen"] is True  # fine-tuning keeps the backbone
    ckpt = torch.load(tmp_path / "ft" / "checkpoint.pt", weights_only=True)
    assert ckpt["train"]["backbone_frozen"] is True  # and a resumed run keeps it frozen
    assert metrics["split"].startswith("train")
    # the architecture's shape (tiny detector input) came from the init file
    assert (
        load_checkpoint(tmp_path / "ft" / "model.pt")["config"]["inference"]["detector_max_side"]
        == 160
    )


def test_non_finite_loss_stops(strip_set: Path, tmp_path: Path) -> None:
    cfg = TrainConfig(
        max_steps=2,
        batch_size=1,
        det_lr=1e30,
        warmup_steps=1,
        grad_clip=1e30,
        detector=TINY_DETECTOR,
        inference=TINY_INFERENCE,
        refiner_fraction=0.0,
    )
    with pytest.raises(NonFiniteLossError, match="last good checkpoint"):
        train(strip_set, tmp_path / "nan", config=cfg, minutes=5, device="cpu", progress=False)


def test_export_overrides_inference(tiny_run: Path, tmp_path: Path) -> None:
    from models.seam.export import export_weights

    out = export_weights(tiny_run / "checkpoint.pt", tmp_path / "s.pt", inference={"max_refine": 1})
    ck = load_checkpoint(out)
    assert "train" not in ck and ck["config"]["inference"]["max_refine"] == 1
    assert ck["config"]["inference"]["detector_max_side"] == 160  # kept
    assert SeamSegmenter.load(out).inference["max_refine"] == 1


def test_a_config_grows_the_refiner_a_file_lacks(
    tiny_run: Path, strip_set: Path, tmp_path: Path
) -> None:
    # the tiny run's refiner has no strip context; a recipe naming it grows it from that file,
    # the shared layers loaded, and the grown file loads for inference with the branch
    _one_step_from(
        tiny_run / "model.pt", strip_set, tmp_path / "grown", refiner={"strip_context": True}
    )
    grown = load_checkpoint(tmp_path / "grown" / "model.pt")
    assert grown["config"]["refiner"]["strip_context"] is True
    assert any(k.startswith("strip4.") for k in grown["refiner"])
    base = load_checkpoint(tiny_run / "model.pt")["refiner"]
    # one refiner step moved the shared layers off the file's values, but they came from it
    assert set(base) < set(grown["refiner"])
    seg = SeamSegmenter.load(tmp_path / "grown" / "model.pt")
    assert seg.refiner is not None and seg.refiner.strip4 is not None


def _ramp(rng: Any) -> tuple[Any, Any]:
    import numpy as np

    v = int(rng.integers(0, 250))
    return np.full((2, 8, 16, 3), v, np.uint8), np.zeros((2, 8, 16), np.float32)


def _broken(rng: Any) -> tuple[Any, Any]:
    raise ValueError("no seam in this crop")


def test_crop_workers_deliver_seeded_batches_and_raise_a_workers_error() -> None:
    from models.seam.train import CropWorkers

    workers = CropWorkers(_ramp, 2, [7, 0])
    try:
        crops, targets = workers.get(timeout_s=60)
        assert crops.shape == (2, 8, 16, 3) and crops.dtype.name == "uint8"
        assert targets.shape == (2, 8, 16)
    finally:
        workers.close()
    assert workers.procs == []
    broken = CropWorkers(_broken, 1, [7, 0])
    with pytest.raises(RuntimeError, match="crop worker 0: ValueError: no seam in this crop"):
        broken.get(timeout_s=60)
    assert broken.procs == []  # a worker's error ends them all


def test_a_fresh_refiner_trains_from_workers_beside_the_files_detector(
    tiny_run: Path, strip_set: Path, tmp_path: Path
) -> None:
    # refiner_from_init false: the file gives the detector only; the refiner is this config's
    # (8 channels where the file's has 16), its crops drawn by two worker processes
    _one_step_from(
        tiny_run / "model.pt",
        strip_set,
        tmp_path / "fresh",
        refiner_from_init=False,
        refiner={"base_channels": 8},
        refiner_workers=2,
        refiner_fraction=1.0,
    )
    out = load_checkpoint(tmp_path / "fresh" / "model.pt")
    base = load_checkpoint(tiny_run / "model.pt")
    assert out["config"]["refiner"]["base_channels"] == 8
    assert tuple(out["refiner"]["stem.0.weight"].shape) == (8, 3, 3, 3)
    steps = load_checkpoint(tmp_path / "fresh" / "checkpoint.pt")["train"]["step"]
    assert steps == {"detector": 0, "refiner": 1}
    key = "roi_heads.box_head.fc6.weight"
    assert torch.equal(out["model"][key], base["model"][key])  # the detector as the file had it
