"""The independent alt wrist renderer: valid COCO, loads through our loader, truth consistent."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from app.errors import InputError
from datasets.synthetic.alt_wrist import HEIGHT, WIDTH, alt_sample, write_alt_wrist_set
from models.seam.data import load_dataset


def _first(seed: int, negative: bool) -> int:
    return next(k for k in range(200) if alt_sample(seed, k)[2]["negative"] == negative)


@pytest.fixture(scope="module")
def alt_set(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("alt")
    write_alt_wrist_set(root, n=3, seed=5)
    return root


def test_annotations_are_valid_coco(alt_set: Path) -> None:
    from pycocotools import mask as mask_utils

    coco = json.loads((alt_set / "annotations.json").read_text())
    assert [c["name"] for c in coco["categories"]] == ["seam"]
    assert len(coco["images"]) == 3
    for im in coco["images"]:
        image = cv2.imread(str(alt_set / "images" / im["file_name"]))
        assert image.shape == (HEIGHT, WIDTH, 3)
        assert 1 / 4.8 <= im["mm_per_px"] <= 1 / 3.2
        assert len(im["seam_line_px"]) > 20
    for ann in coco["annotations"]:
        enc = dict(ann["segmentation"], counts=ann["segmentation"]["counts"].encode())
        assert ann["area"] == pytest.approx(float(mask_utils.area(enc)))
        assert ann["area"] > 30
        assert ann["bbox"] == pytest.approx([float(v) for v in mask_utils.toBbox(enc)])


def test_loader_round_trip_matches_the_drawn_mask(alt_set: Path) -> None:
    ds = load_dataset(alt_set)
    assert len(ds) == 3
    for k, s in enumerate(ds.samples):
        _, mask, rec = alt_sample(5, k)
        if rec["negative"]:
            assert len(s.masks()) == 0
            continue
        assert np.array_equal(s.masks()[0].astype(bool), mask)
        assert s.centerlines and s.centerlines[0] == rec["centerline_px"]
        assert s.seam_line == rec["centerline_px"]


def test_truth_centerline_lies_in_the_flash_mask() -> None:
    _, mask, rec = alt_sample(3, _first(3, negative=False))
    uv = np.round(np.asarray(rec["centerline_px"])).astype(int)
    # the ends may sit in a short break or a rounded cap; nearly all the line is on the flash
    assert mask[uv[:, 1], uv[:, 0]].mean() > 0.85
    # the flash is a strip 2-5 mm wide (+ squeeze-out and blobs), not a blob or the whole image
    width_px = mask.sum() / np.hypot(*np.ptp(uv, axis=0))
    assert 1.5 / rec["mm_per_px"] < width_px < 8.0 / rec["mm_per_px"]


def test_negative_has_no_flash_but_a_seam_line() -> None:
    image, mask, rec = alt_sample(3, _first(3, negative=True))
    assert not mask.any() and rec["flash_width_mm"] == 0.0
    assert len(rec["centerline_px"]) > 20 and image.std() > 5


def test_seeded_and_checked() -> None:
    a, _, _ = alt_sample(9, 2)
    b, _, _ = alt_sample(9, 2)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, alt_sample(9, 3)[0])
    with pytest.raises(InputError, match="n: expected a positive count"):
        write_alt_wrist_set("/nonexistent/never", n=0, seed=1)


def test_flash_styles_change_the_look_not_the_geometry() -> None:
    k = _first(4, negative=False)
    _, _, rec = alt_sample(4, k)
    assert rec["flash_style"] == "bead"
    looks = {}
    for j in range(40):  # the style is drawn per image: find a flat and a ridge one
        img, m, r = alt_sample(4, j, ("bead", "flat", "ridge"))
        if not r["negative"]:
            looks.setdefault(r["flash_style"], (j, img, m))
    assert set(looks) == {"bead", "flat", "ridge"}
    for style, (j, img, m) in looks.items():
        plain, plain_mask, _ = alt_sample(4, j)
        assert np.array_equal(m, plain_mask)  # the same flash, the same truth
        assert np.array_equal(img, plain) == (style == "bead")
    # a flat strip is one colour across: far less spread inside it than a lit, glossy bead
    j, flat, m = looks["flat"]
    inner = cv2.erode(m.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
    bead_j = alt_sample(4, j)[0]
    assert flat[inner].astype(float).std(0).mean() < bead_j[inner].astype(float).std(0).mean()


def test_unknown_flash_style_is_an_input_error() -> None:
    with pytest.raises(InputError, match="styles: expected some of"):
        alt_sample(1, 0, ("bead", "glitter"))


def test_styled_set_records_each_images_look(tmp_path: Path) -> None:
    write_alt_wrist_set(tmp_path, n=4, seed=6, styles=("flat",))
    coco = json.loads((tmp_path / "annotations.json").read_text())
    assert coco["info"]["flash_styles"] == ["flat"]
    assert {im["flash_style"] for im in coco["images"]} == {"flat"}
