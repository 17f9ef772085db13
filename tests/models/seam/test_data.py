"""Data readers: COCO (RLE, polygons), VIA (1 and 2), LabelMe, and bad inputs."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest

from app.errors import InputError
from models.seam.data import encode_mask, load_dataset, load_datasets


def _square_image(root: Path, name: str = "a.png") -> Path:
    (root / "images").mkdir(parents=True, exist_ok=True)
    img = np.full((40, 60, 3), 128, np.uint8)
    cv2.imwrite(str(root / "images" / name), img)
    return root / "images" / name


POLY = [10.0, 10.0, 50.0, 10.0, 50.0, 20.0, 10.0, 20.0]


def _coco(root: Path, seg: object, cat: str = "seam", file_name: str = "a.png") -> Path:
    data = {
        "images": [{"id": 1, "file_name": file_name, "width": 60, "height": 40}],
        "annotations": [
            {"id": 1, "image_id": 1, "category_id": 1, "segmentation": seg, "iscrowd": 0}
        ],
        "categories": [{"id": 1, "name": cat}],
    }
    (root / "annotations.json").write_text(json.dumps(data))
    return root


def test_coco_rle_and_polygon_agree(tmp_path: Path) -> None:
    _square_image(tmp_path / "p")
    _square_image(tmp_path / "r")
    poly = load_dataset(_coco(tmp_path / "p", [POLY]))
    mask = poly.samples[0].masks()[0]
    rle = load_dataset(_coco(tmp_path / "r", encode_mask(mask)))
    assert poly.format == rle.format == "coco"
    assert np.array_equal(rle.samples[0].masks()[0], mask)
    assert 350 <= mask.sum() <= 460  # 40 x 10 px rectangle, +- the polygon rasterisation


def test_coco_strip_set_reads_with_negatives(strip_set: Path) -> None:
    ds = load_dataset(strip_set)
    assert len(ds) == 6
    gt = ds.coco_ground_truth()
    assert len(gt["annotations"]) == sum(len(s.instances) for s in ds.samples)
    assert all(s.masks().shape[1:] == (120, 160) for s in ds.samples)


def test_via2_project_and_via1_export(tmp_path: Path) -> None:
    _square_image(tmp_path)
    region = {
        "shape_attributes": {
            "name": "polygon",
            "all_points_x": [10, 50, 50, 10],
            "all_points_y": [10, 10, 20, 20],
        },
        "region_attributes": {"name": "seam"},
    }
    v2 = {
        "_via_settings": {},
        "_via_img_metadata": {"a.png123": {"filename": "a.png", "size": 123, "regions": [region]}},
    }
    (tmp_path / "annotations.json").write_text(json.dumps(v2))
    ds = load_dataset(tmp_path)
    assert ds.format == "via" and ds.samples[0].masks().sum() > 300
    v1 = {"a.png123": {"filename": "a.png", "size": 123, "regions": {"0": region}}}
    (tmp_path / "annotations.json").unlink()
    (tmp_path / "via_region_data.json").write_text(json.dumps(v1))
    assert load_dataset(tmp_path).samples[0].masks().sum() > 300


def test_labelme(tmp_path: Path) -> None:
    _square_image(tmp_path)
    lm = {
        "imagePath": "images/a.png",
        "imageHeight": 40,
        "imageWidth": 60,
        "shapes": [
            {
                "label": "seam",
                "shape_type": "polygon",
                "points": [[10, 10], [50, 10], [50, 20], [10, 20]],
            }
        ],
    }
    (tmp_path / "a.json").write_text(json.dumps(lm))
    ds = load_dataset(tmp_path)
    assert ds.format == "labelme" and len(ds.samples[0].instances) == 1


def test_missing_image_is_named(tmp_path: Path) -> None:
    _square_image(tmp_path)
    with pytest.raises(InputError, match=r"nope\.png"):
        load_dataset(_coco(tmp_path, [POLY], file_name="nope.png"))


def test_zero_area_polygon(tmp_path: Path) -> None:
    _square_image(tmp_path)
    with pytest.raises(InputError, match="zero-area"):
        load_dataset(_coco(tmp_path, [[10.0, 10.0, 20.0, 10.0, 30.0, 10.0]]))


def test_unknown_category(tmp_path: Path) -> None:
    _square_image(tmp_path)
    with pytest.raises(InputError, match="unknown category"):
        load_dataset(_coco(tmp_path, [POLY], cat="frame"))


def test_corrupt_image_is_input_error(tmp_path: Path, strip_set: Path) -> None:
    from models.seam.train import ImageCache

    bad = tmp_path / "bad"
    shutil.copytree(strip_set, bad)
    (bad / "images" / "0000.png").write_bytes(b"\x89PNG\r\n\x1a\n garbage")
    with pytest.raises(InputError, match=r"0000\.png"):
        ImageCache(load_dataset(bad))


def test_not_a_data_set(tmp_path: Path) -> None:
    with pytest.raises(InputError, match=r"annotations\.json"):
        load_dataset(tmp_path)
    (tmp_path / "annotations.json").write_text("{not json")
    with pytest.raises(InputError, match="JSON"):
        load_dataset(tmp_path)


def test_several_sets_train_as_one(tmp_path: Path, strip_set: Path) -> None:
    _square_image(tmp_path / "c")
    coco = _coco(tmp_path / "c", [POLY])
    merged = load_datasets([strip_set, coco])
    assert len(merged) == 7 and merged.format == "coco"
    assert [s.image_id for s in merged.samples] == list(range(1, 8))  # renumbered, unique
    assert merged.samples[-1].path == coco / "images" / "a.png"
    gt = merged.coco_ground_truth()
    assert len({im["id"] for im in gt["images"]}) == 7
    assert load_datasets([coco]).samples[0].image_id == 1
    with pytest.raises(InputError, match="at least one"):
        load_datasets([])
    with pytest.raises(InputError, match="none"):
        load_datasets([coco, tmp_path / "none"])


def test_coco_image_seam_line(tmp_path: Path) -> None:
    _square_image(tmp_path)
    root = _coco(tmp_path, [POLY])
    data = json.loads((root / "annotations.json").read_text())
    data["images"][0]["seam_line_px"] = [[1.0, 2.0], [30.0, 20.0]]
    (root / "annotations.json").write_text(json.dumps(data))
    assert load_dataset(root).samples[0].seam_line == [[1.0, 2.0], [30.0, 20.0]]
    data["images"][0]["seam_line_px"] = [1.0, 2.0]
    (root / "annotations.json").write_text(json.dumps(data))
    with pytest.raises(InputError, match="seam_line_px"):
        load_dataset(root)


def test_coco_image_partly_cleaned_flag(tmp_path: Path) -> None:
    _square_image(tmp_path)
    root = _coco(tmp_path, [POLY])
    assert load_dataset(root).samples[0].partly_cleaned is None
    data = json.loads((root / "annotations.json").read_text())
    data["images"][0]["partly_cleaned"] = True
    (root / "annotations.json").write_text(json.dumps(data))
    assert load_dataset(root).samples[0].partly_cleaned is True
    data["images"][0]["partly_cleaned"] = "yes"
    (root / "annotations.json").write_text(json.dumps(data))
    with pytest.raises(InputError, match="partly_cleaned: expected true or false"):
        load_dataset(root)
