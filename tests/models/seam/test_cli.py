"""CLI exit codes of train / evaluate / detect."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from app.cli import main


def test_evaluate_prints_contract_json(
    tiny_run: Path, strip_set: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "eval" / "metrics.json"
    rc = main(
        [
            "evaluate",
            "--data",
            str(strip_set),
            "--weights",
            str(tiny_run / "model.pt"),
            "--out",
            str(out),
            "--worst",
            "2",
        ]
    )
    assert rc == 0
    data = json.loads(capsys.readouterr().out)
    assert set(data["segm"]) == {"AP", "AP50", "AP75", "at_iou"}
    assert set(data["segm"]["at_iou"]) == {"0.50", "0.60", "0.75", "0.80", "0.90"}
    for key in ("images", "mean_iou", "false_positive_images", "ms_per_image"):
        assert key in data
    assert json.loads(out.read_text()) == data
    assert len(list((out.parent / "overlays").glob("*.png"))) == 2
    seams = json.loads((out.parent / "seams.json").read_text())
    labelled = sum(len(a) for a in _labelled_seams(strip_set))
    assert len(seams) == labelled > 0
    for row in seams:
        assert set(row) == {"image", "iou", "width_px"} and 0.0 <= row["iou"] <= 1.0
        assert row["width_px"] > 0
    assert sum(b["seams"] for b in data["iou_0.90_by_width"].values()) == labelled


def _labelled_seams(root: Path) -> list[list[object]]:
    from models.seam.data import load_dataset

    return [s.instances for s in load_dataset(root).samples]


def test_detect_exit_codes(
    tiny_run: Path, strip_set: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    image = strip_set / "images" / "0000.png"
    # a threshold of 0 reports every detection; an impossible one finds nothing (exit 3)
    rc = main(
        [
            "detect",
            str(image),
            "--weights",
            str(tiny_run / "model.pt"),
            "--out",
            str(tmp_path / "d"),
            "--min-score",
            "2",
        ]
    )
    assert rc == 3 and "error" in json.loads(capsys.readouterr().out)
    assert json.loads((tmp_path / "d" / "detections.json").read_text()) == []
    bad = tmp_path / "bad.png"
    bad.write_bytes(b"not an image")
    assert (
        main(["detect", str(bad), "--weights", str(tiny_run / "model.pt"), "--out", str(tmp_path)])
        == 2
    )
    trunc = tmp_path / "t.pt"
    trunc.write_bytes((tiny_run / "model.pt").read_bytes()[:1000])
    assert main(["detect", str(image), "--weights", str(trunc), "--out", str(tmp_path)]) == 2
    assert "truncated" in capsys.readouterr().err


def test_detect_writes_masks(
    tiny_run: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    img = np.full((120, 160, 3), 90, np.uint8)
    cv2.line(img, (10, 20), (150, 100), (200, 200, 200), 5)
    path = tmp_path / "x.png"
    cv2.imwrite(str(path), img)
    rc = main(
        [
            "detect",
            str(path),
            "--weights",
            str(tiny_run / "model.pt"),
            "--out",
            str(tmp_path / "o"),
            "--min-score",
            "0",
        ]
    )
    dets = json.loads((tmp_path / "o" / "detections.json").read_text())
    assert rc in (0, 3)  # an untrained model may or may not see a seam
    assert len(list((tmp_path / "o").glob("x_seam*.png"))) == len(dets)
    for d in dets:
        assert d["segmentation"]["size"] == [120, 160] and d["file_name"] == "x.png"


def test_train_and_evaluate_usage_errors(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["train", "--data", str(tmp_path / "none"), "--out", str(tmp_path / "r")]) == 2
    assert "not found" in capsys.readouterr().err
    assert main(["evaluate", "--data", str(tmp_path / "none")]) == 2
    with pytest.raises(SystemExit) as exc:
        main(["train", "--out", "x"])
    assert exc.value.code == 2


def test_a_bad_refiner_scale_range_is_a_one_line_error(
    tmp_path: Path, strip_set: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    recipe = tmp_path / "recipe.yaml"
    recipe.write_text("refiner_scale_range: [1.2, 0.6]\n")
    args = [
        "train",
        "--data",
        str(strip_set),
        "--out",
        str(tmp_path / "r"),
        "--config",
        str(recipe),
    ]
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert "recipe.yaml: refiner_scale_range" in err and "low <= high" in err
    assert "\n" not in err and not (tmp_path / "r" / "checkpoint.pt").exists()
