"""`seampath synth fixed|wrist` writers: layout, truth, COCO validity, bad input."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from app.errors import InputError
from calibration.camera_io import load_camera
from datasets.synthetic.fixed_set import is_cluttered, write_fixed_set
from datasets.synthetic.wrist_set import wrist_sample, write_wrist_set


@pytest.fixture(scope="module")
def fixed_dir(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("fixed")
    write_fixed_set(out, n=2, seed=4, progress=False)
    return out


def test_fixed_set_layout_and_truth(fixed_dir: Path) -> None:
    truth = json.loads((fixed_dir / "truth.json").read_text())
    assert len(truth["images"]) == 2
    assert [r["cluttered"] for r in truth["images"]] == [False, True]
    for rec in truth["images"]:
        img = cv2.imread(str(fixed_dir / rec["file"]))
        assert img.shape == (1024, 1280, 3)
        cam = load_camera(fixed_dir / rec["camera"])
        assert cam.base_from_camera is not None
        uv = cam.project_base(rec["corner_base_m"])
        assert uv == pytest.approx(rec["corner_px"], abs=1e-6)
        assert 0 <= uv[0] < 1280 and 0 <= uv[1] < 1024
        assert rec["corner_base_m"][2] == pytest.approx(rec["plane_z"])
        assert np.linalg.norm(rec["seam_direction_base"]) == pytest.approx(1.0)
        assert 0.06 <= rec["profile_width_m"] <= 0.12
    assert load_camera(fixed_dir / "camera.yaml").width == 1280


def test_cli_fixed_image_k_does_not_depend_on_n(fixed_dir: Path, tmp_path: Path) -> None:
    from app.cli import main

    assert main(["synth", "fixed", str(tmp_path), "--n", "1", "--seed", "4"]) == 0
    a = cv2.imread(str(tmp_path / "images" / "000000.png"))
    b = cv2.imread(str(fixed_dir / "images" / "000000.png"))
    assert np.array_equal(a, b)


def test_table_choice() -> None:
    assert [is_cluttered("mixed", k) for k in range(4)] == [False, True, False, True]
    assert not is_cluttered("plain", 1) and is_cluttered("cluttered", 0)
    with pytest.raises(InputError, match="table"):
        is_cluttered("messy", 0)


def test_wrist_set_is_valid_coco(tmp_path: Path) -> None:
    from pycocotools import mask as mask_utils
    from pycocotools.coco import COCO

    write_wrist_set(tmp_path, n=3, seed=2, progress=False)
    coco = COCO(str(tmp_path / "annotations.json"))
    assert coco.getCatIds(catNms=["seam"]) == [1]
    assert len(coco.getImgIds()) == 3
    for img in coco.dataset["images"]:
        assert (tmp_path / "images" / img["file_name"]).is_file()
    anns = coco.dataset["annotations"]
    assert anns
    for ann in anns:
        img = coco.imgs[ann["image_id"]]
        m = coco.annToMask(ann)
        assert m.shape == (img["height"], img["width"])
        assert ann["area"] == m.sum() and ann["iscrowd"] == 0
        assert isinstance(ann["segmentation"]["counts"], str)  # RLE, not polygons
        x, y, w, h = ann["bbox"]
        vs, us = np.nonzero(m)
        assert (x, y, x + w, y + h) == (us.min(), vs.min(), us.max() + 1, vs.max() + 1)
        assert 0.2 <= ann["mm_per_px"] <= 0.35
        assert len(ann["centerline_px"]) > 10
    # RLE decodes to exactly the renderer's mask
    ann = anns[0]
    _, _, rec = wrist_sample(2, ann["image_id"] - 1)
    assert np.array_equal(mask_utils.decode(ann["segmentation"]), rec["mask"].astype(np.uint8))


def test_wrist_negatives_have_no_flash() -> None:
    _, rendered, rec = wrist_sample(3, 0, negative=True)
    assert rec["negative"] and not rendered.seam_mask.any()


def test_out_that_is_a_file_is_rejected(tmp_path: Path) -> None:
    f = tmp_path / "file"
    f.write_text("x")
    with pytest.raises(InputError, match="existing file"):
        write_fixed_set(f, n=1, seed=0, progress=False)
    with pytest.raises(InputError, match="existing file"):
        write_wrist_set(f, n=1, seed=0, progress=False)


def test_cli_bad_out_is_one_line_exit_2(tmp_path: Path, capsys) -> None:
    from app.cli import main

    f = tmp_path / "a_file"
    f.write_text("x")
    assert main(["synth", "wrist", str(f), "--n", "1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) >= 1 and "a_file" in err[-1] and "existing file" in err[-1]


def test_wrist_fractions_change_the_mix_not_the_draws(tmp_path: Path) -> None:
    from app.cli import main

    # every image cleaned: no annotations, each image recorded as a negative
    assert main(["synth", "wrist", str(tmp_path / "neg"), "--n", "2", "--negatives", "1"]) == 0
    coco = json.loads((tmp_path / "neg" / "annotations.json").read_text())
    assert coco["annotations"] == [] and all(im["negative"] for im in coco["images"])
    assert coco["info"]["negative_fraction"] == 1.0
    # the default fractions give the default set, draw for draw
    _, a, rec_a = wrist_sample(5, 1)
    _, b, rec_b = wrist_sample(5, 1, negative_fraction=0.15, partly_cleaned_fraction=0.12)
    assert np.array_equal(a.image, b.image) and rec_a["negative"] == rec_b["negative"]
    # every seam half-cleaned
    _, _, rec = wrist_sample(5, 1, negative_fraction=0.0, partly_cleaned_fraction=1.0)
    assert rec["partly_cleaned"] and not rec["never_flashed"]


@pytest.mark.parametrize("flag", ["--negatives", "--partly-cleaned"])
def test_cli_wrist_fraction_out_of_range_is_exit_2(tmp_path: Path, capsys, flag: str) -> None:
    from app.cli import main

    assert main(["synth", "wrist", str(tmp_path / "x"), "--n", "1", flag, "1.5"]) == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert "fraction" in err and "1.5" in err
    assert not (tmp_path / "x").exists()  # nothing half-written


def test_wrist_qualities_image_the_same_scene_and_truth() -> None:
    _, drawn, rec = wrist_sample(11, 0, negative_fraction=0.0)
    looks = {
        q: wrist_sample(11, 0, negative_fraction=0.0, quality=q)
        for q in ("lossless", "sharp", "ideal")
    }
    for q, (_, rendered, r) in looks.items():
        assert np.array_equal(rendered.seam_mask, drawn.seam_mask), q
        assert r["jpeg_quality"] is None and r["centerline_px"] == rec["centerline_px"], q
    # lossless: the very pixels the drawn set encodes; the others cleaner, not another scene
    assert np.array_equal(looks["lossless"][1].image, drawn.image)
    ideal = looks["ideal"][1].image
    assert np.array_equal(
        ideal, wrist_sample(11, 0, negative_fraction=0.0, quality="ideal")[1].image
    )
    row_noise = [
        float(np.abs(np.diff(im.astype(np.float32), axis=1)).mean()) for im in (drawn.image, ideal)
    ]
    assert row_noise[1] < row_noise[0]
    with pytest.raises(InputError, match="quality: expected one of"):
        wrist_sample(11, 0, quality="perfect")
