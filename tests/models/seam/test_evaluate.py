"""The evaluation wrapper against pycocotools' published numbers and simple exact cases."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from pycocotools import mask as mask_utils

from models.seam.data import encode_mask
from models.seam.evaluate import coco_eval, segm_by_kind, segm_summary

REF = "coco_eval_reference_faster_coco_eval"


def _expected(external: Path) -> dict:
    return json.loads((external / REF / "EXPECTED.json").read_text())


@pytest.mark.parametrize("iou_type", ["bbox", "segm"])
def test_matches_pycocotools_demo_stats(external: Path, iou_type: str) -> None:
    exp = _expected(external)["cocoapi_fake100"]
    root = external / REF
    gt = json.loads((root / exp["gt"]).read_text())
    results = json.loads((root / exp[iou_type]["results"]).read_text())
    ev = coco_eval(gt, results, iou_type)
    np.testing.assert_allclose(ev.stats, exp[iou_type]["stats"], atol=1e-10)


def test_matches_small_segm_case(external: Path) -> None:
    case = _expected(external)["small_segm_test_coco_eval"]
    root = external / REF
    gt = json.loads((root / case["gt"]).read_text())
    dt = json.loads((root / case["dt"]).read_text())
    heights = {im["id"]: (im["height"], im["width"]) for im in gt["images"]}
    results = []
    for ann in dt:  # as the reference does: polygons merged into one RLE, bbox dropped
        h, w = heights[ann["image_id"]]
        rle = mask_utils.merge(mask_utils.frPyObjects(ann["segmentation"], h, w))
        results.append(
            {
                "image_id": ann["image_id"],
                "category_id": ann["category_id"],
                "score": ann["score"],
                "segmentation": rle,
            }
        )
    ev = coco_eval(gt, results, "segm")
    want = case["stats_as_dict"]
    assert ev.stats[0] == pytest.approx(want["AP_all"], abs=1e-12)
    assert ev.stats[1] == pytest.approx(want["AP_50"], abs=1e-12)
    assert ev.stats[2] == pytest.approx(want["AP_75"], abs=1e-12)
    assert ev.stats[4] == pytest.approx(want["AP_medium"], abs=1e-12)


def _strip_gt(n: int) -> tuple[dict, list[np.ndarray]]:
    images, anns, masks = [], [], []
    for i in range(n):
        m = np.zeros((60, 80), np.uint8)
        m[20 + i : 30 + i, 5:75] = 1
        masks.append(m)
        images.append({"id": i + 1, "file_name": f"{i}.png", "width": 80, "height": 60})
        rle = encode_mask(m)
        anns.append(
            {
                "id": i + 1,
                "image_id": i + 1,
                "category_id": 1,
                "segmentation": rle,
                "area": int(m.sum()),
                "bbox": [5, 20 + i, 70, 10],
                "iscrowd": 0,
            }
        )
    return {"images": images, "annotations": anns, "categories": [{"id": 1, "name": "seam"}]}, masks


def test_perfect_and_shifted_detections() -> None:
    gt, masks = _strip_gt(4)
    perfect = [
        {"image_id": i + 1, "category_id": 1, "score": 0.9, "segmentation": encode_mask(m)}
        for i, m in enumerate(masks)
    ]
    s = segm_summary(gt, perfect)
    assert s["AP"] == pytest.approx(1.0) and all(
        v == pytest.approx(1.0) for v in s["at_iou"].values()
    )
    # one row thicker: IoU 10/11 = 0.909 passes 0.90; two rows: 10/12 = 0.83 fails 0.90, passes 0.80
    thick = []
    for i, m in enumerate(masks):
        t = m.copy()
        ys = np.nonzero(m.any(1))[0]
        t[ys.max() + 1 : ys.max() + 1 + (1 if i < 2 else 2), 5:75] = 1
        thick.append(
            {
                "image_id": i + 1,
                "category_id": 1,
                "score": 0.9 - 0.1 * i,
                "segmentation": encode_mask(t),
            }
        )
    s = segm_summary(gt, thick)
    assert s["at_iou"]["0.80"] == pytest.approx(1.0)
    assert 0.4 < s["at_iou"]["0.90"] < 0.6
    assert segm_summary(gt, [])["AP"] == 0.0


def test_scores_apart_whole_and_partly_cleaned_seams() -> None:
    """Images 1-2 whole seams found exactly, images 3-4 partly cleaned ones two rows too thick:
    the whole seams score 1 at IoU 0.9, the partly cleaned 0, and together in between."""
    gt, masks = _strip_gt(4)
    res = []
    for i, m in enumerate(masks):
        t = m.copy()
        if i >= 2:
            ys = np.nonzero(m.any(1))[0]
            t[ys.max() + 1 : ys.max() + 3, 5:75] = 1
        res.append(
            {"image_id": i + 1, "category_id": 1, "score": 0.9, "segmentation": encode_mask(t)}
        )
    kinds = segm_by_kind(gt, res, {1: False, 2: False, 3: True, 4: True})
    assert kinds["whole_seams"]["images"] == 2 and kinds["whole_seams"]["seams"] == 2
    assert kinds["whole_seams"]["at_iou"]["0.90"] == pytest.approx(1.0)
    assert kinds["partly_cleaned"]["at_iou"]["0.90"] == pytest.approx(0.0)
    assert kinds["partly_cleaned"]["at_iou"]["0.80"] == pytest.approx(1.0)
    assert 0.0 < segm_summary(gt, res)["at_iou"]["0.90"] < 1.0
    assert segm_by_kind(gt, res, dict.fromkeys(range(1, 5))) == {}


def test_single_threshold_run_agrees_with_slice() -> None:
    """at_iou["0.90"] equals COCOeval run with params.iouThrs = [0.9] alone."""
    gt, masks = _strip_gt(3)
    rng = np.random.default_rng(0)
    res = []
    for i, m in enumerate(masks):
        t = m.copy()
        t[:, : int(rng.integers(5, 12))] = 0
        res.append(
            {
                "image_id": i + 1,
                "category_id": 1,
                "score": float(rng.random()),
                "segmentation": encode_mask(t),
            }
        )
    summary = segm_summary(gt, res)
    for thr in ("0.75", "0.90"):
        ev = coco_eval(gt, res, "segm", iou_thrs=[float(thr)])
        p = ev.eval["precision"][0, :, 0, 0, 2]
        assert summary["at_iou"][thr] == pytest.approx(float(p[p > -1].mean()))


class _ScriptedSegmenter:
    """Returns, per image (in order), the true mask with a given score and/or a stray detection."""

    def __init__(self, plan: dict[str, tuple[float | None, float | None]]) -> None:
        self.plan = plan
        self.score_threshold = 0.5
        self.masks: dict[str, np.ndarray] = {}

    def predict(self, image: np.ndarray) -> list:
        from models.seam.infer import Detection, mask_box

        key = str(int(image[0, 0, 0]))  # images are tagged by their first pixel
        true_score, stray_score = self.plan[key]
        out = []
        if true_score is not None:
            m = self.masks[key]
            out.append(Detection(m, true_score, mask_box(m)))
        if stray_score is not None:
            m = np.zeros(image.shape[:2], bool)
            m[:3, :] = True
            out.append(Detection(m, stray_score, mask_box(m)))
        return out


def _scripted_set(tmp_path, pos_scores, neg_strays):
    """A 12-image strip set and a segmenter that finds image k's seam with the next of
    ``pos_scores`` and puts a stray detection on the next negative with the next of
    ``neg_strays``."""
    import cv2

    from models.seam.data import load_dataset
    from tests.models.seam.strips import make_strip_set

    ds = load_dataset(make_strip_set(tmp_path / "set", n=12, seed=5, negatives=0.3))
    seg = _ScriptedSegmenter({})
    pos, neg = iter(pos_scores), iter(neg_strays)
    for k, s in enumerate(ds.samples):
        img = cv2.imread(str(s.path))
        img[0, 0, 0] = k  # the scripted segmenter recognises the image by this pixel
        cv2.imwrite(str(s.path), img)
        gts = s.masks()
        if len(gts):
            seg.masks[str(k)] = gts[0].astype(bool)
            seg.plan[str(k)] = (next(pos), None)
        else:
            seg.plan[str(k)] = (None, next(neg))
    negatives = [v[1] for v in seg.plan.values() if v[0] is None]
    positives = [v[0] for v in seg.plan.values() if v[0] is not None]
    return ds, seg, positives, negatives


def test_score_threshold_keeps_negatives_clean(tmp_path) -> None:
    """Negatives with stray detections at 0.9 and 0.6 (the 5 % limit admits none of them): the
    threshold rises above 0.9, which loses the seam found at 0.85 and keeps the others."""
    from models.seam.evaluate import choose_score_threshold

    ds, seg, positives, negatives = _scripted_set(
        tmp_path, [0.95, 0.85, 0.97, 0.99] * 3, [0.9, 0.6] * 6
    )
    assert 0.9 in negatives and 0.85 in positives
    choice = choose_score_threshold(seg, ds, max_negative_fp=0.05)
    assert choice["negatives"] == len(negatives) and choice["fp_images"] == 0
    assert 0.9 < choice["threshold"] <= 0.95
    assert choice["found"] == sum(1 for v in positives if v >= 0.95)


def test_score_threshold_by_fewest_wrong_answers(tmp_path) -> None:
    """Without the negatives cap: a stray at 0.9 on a clean image costs one, like a seam missed,
    so the threshold stays low enough to find the seam at 0.85."""
    from models.seam.evaluate import choose_score_threshold

    ds, seg, positives, negatives = _scripted_set(
        tmp_path, [0.95, 0.85, 0.97, 0.99, 0.88] * 3, [0.9] + [0.3] * 11
    )
    assert len(negatives) >= 2 and 0.85 in positives
    choice = choose_score_threshold(seg, ds)
    assert choice["threshold"] <= 0.85
    assert choice["found"] == choice["seams"]
    assert choice["fp_images"] == 1


def test_score_threshold_sits_in_the_middle_of_the_gap(tmp_path) -> None:
    """Seams scored 0.8-0.99, strays on clean images up to 0.2: any threshold between makes no
    mistake, and the chosen one keeps the widest margin to both (not the stray's own score)."""
    from models.seam.evaluate import choose_score_threshold

    # scores just below round numbers: candidates rounded to 4 places once lost this seam
    ds, seg, positives, negatives = _scripted_set(
        tmp_path, [0.95, 0.79996, 0.97, 0.99] * 3, [0.19996, 0.07] * 6
    )
    assert min(positives) == 0.79996 and max(negatives) == 0.19996
    choice = choose_score_threshold(seg, ds)
    assert choice["threshold"] == pytest.approx(0.5, abs=1e-3)
    assert choice["found"] == choice["seams"] and choice["fp_images"] == 0


def test_seam_width_is_area_over_skeleton_length() -> None:
    from models.seam.evaluate import seam_width_px

    m = np.zeros((120, 400), bool)
    m[50:58, 20:380] = True  # 8 x 360 px
    assert seam_width_px(m) == pytest.approx(8.0, rel=0.05)
    assert seam_width_px(np.zeros((10, 10), bool)) == 0.0


def test_high_iou_share_and_its_interval_over_images() -> None:
    from models.seam.evaluate import high_iou_share

    assert high_iou_share([]) is None
    sure = [{"image": f"{k}.png", "iou": 0.95} for k in range(20)]
    assert high_iou_share(sure) == {
        "iou": 0.9,
        "seams": 20,
        "images_with_seams": 20,
        "share": 1.0,
        "bootstrap_95": [1.0, 1.0],
    }
    # 3 of 4 seams reach 0.9; an image's two seams are drawn together
    mixed = [{"image": f"{k}.png", "iou": 0.95 if k % 4 else 0.5} for k in range(40)] + [
        {"image": "0.png", "iou": 0.3}
    ]
    small = high_iou_share(mixed)
    assert small is not None and small["images_with_seams"] == 40 and small["seams"] == 41
    assert small["share"] == pytest.approx(30 / 41, abs=1e-4)
    lo, hi = small["bootstrap_95"]
    assert 0.5 < lo < small["share"] < hi < 0.95
    large = high_iou_share([{**r, "image": f"{n}-{r['image']}"} for n in range(10) for r in mixed])
    assert large is not None and large["share"] == small["share"]
    assert large["bootstrap_95"][1] - large["bootstrap_95"][0] < 0.5 * (hi - lo)


def test_high_iou_share_by_width_bin() -> None:
    from models.seam.evaluate import high_iou_by_width

    seams = [
        {"iou": 0.95, "width_px": 7.0},
        {"iou": 0.85, "width_px": 8.5},
        {"iou": 0.91, "width_px": 12.0},
        {"iou": 0.0, "width_px": 20.0},
        {"iou": 0.93, "width_px": 14.0},
    ]
    table = high_iou_by_width(seams)
    assert table["under_10_px"] == {"seams": 2, "share": 0.5}
    assert table["10_to_14_px"] == {"seams": 1, "share": 1.0}
    assert table["14_px_up"] == {"seams": 2, "share": 0.5}  # 14.0 is in the top bin
    assert high_iou_by_width([])["under_10_px"] == {"seams": 0, "share": None}
