"""Seam data sets: COCO, VIA and LabelMe JSON readers behind one ``SeamDataset``.

A data set directory holds its images under ``images/`` (or beside the JSON) and one of:

* ``annotations.json`` in COCO instance-segmentation form (polygons, RLE or uncompressed RLE;
  images without annotations are negatives);
* a VIA project or export (``annotations.json`` or ``via_region_data.json``; VIA 1 and 2,
  polygon / polyline-closed / rect regions) — the tool the original work labelled with;
* LabelMe files, one ``*.json`` per image (``shapes`` with ``polygon`` / ``rectangle``).

The format is detected from the content, not the file name. Every instance must be a seam
(category or label ``seam``); anything else — a missing image, a zero-area polygon, an unknown
category — is an InputError naming the file and the annotation.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from pycocotools import mask as mask_utils

from app.errors import InputError

SEAM = "seam"
ANNOTATION_FILES = ("annotations.json", "via_region_data.json", "via_project.json")


@dataclass
class Instance:
    """One labelled seam: COCO-style segmentation (RLE dict or list of flat polygons)."""

    segmentation: Any
    iscrowd: int = 0
    source: str = ""  # "file: annotation 7", for error messages


@dataclass
class Sample:
    image_id: int
    file_name: str
    path: Path
    width: int
    height: int
    instances: list[Instance] = field(default_factory=list)
    centerlines: list[list[list[float]]] = field(default_factory=list)
    # where the seam runs or ran (COCO image field "seam_line_px", [[u, v], ...]), known even
    # on a cleaned corner: the knife trace and weld line there are the likeliest false seam
    seam_line: list[list[float]] = field(default_factory=list)
    # COCO image field "partly_cleaned" (our generators write it): what a pass left of a seam,
    # scored apart by evaluation; None where the source does not say
    partly_cleaned: bool | None = None

    def masks(self) -> np.ndarray:
        """Instance masks, uint8[N, H, W] (crowd regions excluded)."""
        ms = [instance_mask(i, self.height, self.width) for i in self.instances if not i.iscrowd]
        if not ms:
            return np.zeros((0, self.height, self.width), np.uint8)
        return np.stack(ms)


@dataclass
class SeamDataset:
    root: Path
    format: str
    samples: list[Sample]

    def __len__(self) -> int:
        return len(self.samples)

    def coco_ground_truth(self) -> dict[str, Any]:
        """COCO GT dict with every instance as compressed RLE (for pycocotools)."""
        images, anns = [], []
        for s in self.samples:
            images.append(
                {"id": s.image_id, "file_name": s.file_name, "width": s.width, "height": s.height}
            )
            for inst in s.instances:
                rle = to_rle(inst.segmentation, s.height, s.width)
                anns.append(
                    {
                        "id": len(anns) + 1,
                        "image_id": s.image_id,
                        "category_id": 1,
                        "segmentation": rle,
                        "area": float(mask_utils.area(rle)),
                        "bbox": [float(v) for v in mask_utils.toBbox(rle)],
                        "iscrowd": int(inst.iscrowd),
                    }
                )
        return {
            "images": images,
            "annotations": anns,
            "categories": [{"id": 1, "name": SEAM, "supercategory": "flash"}],
        }


# ----------------------------------------------------------------------------- masks


def to_rle(segmentation: Any, height: int, width: int) -> dict[str, Any]:
    """Compressed RLE (``counts`` as str) from polygons, uncompressed or compressed RLE."""
    if isinstance(segmentation, dict):
        if isinstance(segmentation.get("counts"), list):
            rle = mask_utils.frPyObjects(segmentation, height, width)
        else:
            rle = {"size": list(segmentation["size"]), "counts": segmentation["counts"]}
    else:
        rle = mask_utils.merge(mask_utils.frPyObjects(segmentation, height, width))
    counts = rle["counts"]
    return {
        "size": [int(rle["size"][0]), int(rle["size"][1])],
        "counts": counts.decode("ascii") if isinstance(counts, bytes) else counts,
    }


def instance_mask(instance: Instance, height: int, width: int) -> np.ndarray:
    rle = to_rle(instance.segmentation, height, width)
    rle = {"size": rle["size"], "counts": rle["counts"].encode("ascii")}
    return mask_utils.decode(rle).astype(np.uint8)


def encode_mask(mask: np.ndarray) -> dict[str, Any]:
    """bool/uint8[H, W] → compressed RLE with ``counts`` as str (JSON-ready)."""
    rle = mask_utils.encode(np.asfortranarray(mask.astype(np.uint8)))
    return {"size": [int(rle["size"][0]), int(rle["size"][1])], "counts": rle["counts"].decode()}


# ----------------------------------------------------------------------------- helpers


def _image_size(path: Path) -> tuple[int, int]:
    """(width, height) from the file header; InputError for a file that is not an image."""
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(path) as im:
            return int(im.width), int(im.height)
    except (UnidentifiedImageError, OSError) as exc:
        raise InputError(f"{path}: expected a PNG/JPEG image, could not read it ({exc})") from None


def _resolve_image(root: Path, name: str, source: str) -> Path:
    for cand in (root / "images" / name, root / name, root / "images" / Path(name).name):
        if cand.is_file():
            return cand
    raise InputError(f"{source}: names image {name!r}, not found under {root}/images or {root}")


def _check_polygons(polys: list[list[float]], height: int, width: int, source: str) -> None:
    if not polys:
        raise InputError(f"{source}: segmentation: expected at least one polygon, got none")
    for poly in polys:
        if len(poly) < 6 or len(poly) % 2:
            raise InputError(
                f"{source}: segmentation: expected a polygon of >= 3 x,y points, got {len(poly)} numbers"
            )
        if not all(isinstance(v, int | float) and np.isfinite(v) for v in poly):
            raise InputError(f"{source}: segmentation: expected finite numbers")
    rle = mask_utils.merge(mask_utils.frPyObjects(polys, height, width))
    if float(mask_utils.area(rle)) < 1.0:
        raise InputError(f"{source}: segmentation: zero-area polygon (covers no pixel)")


def _check_rle(seg: dict[str, Any], height: int, width: int, source: str) -> None:
    size = seg.get("size")
    if not isinstance(size, list | tuple) or len(size) != 2 or "counts" not in seg:
        raise InputError(f"{source}: segmentation: expected RLE with 'size' and 'counts'")
    if [int(size[0]), int(size[1])] != [height, width]:
        raise InputError(
            f"{source}: segmentation.size: expected [{height}, {width}] (the image), got {list(size)}"
        )
    try:
        area = float(mask_utils.area(to_rle(seg, height, width)))
    except (ValueError, TypeError) as exc:
        raise InputError(f"{source}: segmentation: could not decode the RLE ({exc})") from None
    if area < 1.0:
        raise InputError(f"{source}: segmentation: zero-area mask (covers no pixel)")


def _check_label(label: Any, source: str, field_name: str) -> None:
    if str(label).strip().lower() != SEAM:
        raise InputError(
            f"{source}: {field_name}: expected {SEAM!r}, got {label!r} (unknown category)"
        )


# ----------------------------------------------------------------------------- readers


def _read_coco(root: Path, ann_path: Path, data: dict[str, Any]) -> list[Sample]:
    cats = {c["id"]: c.get("name") for c in data.get("categories", [])}
    samples: dict[int, Sample] = {}
    for img in data["images"]:
        src = f"{ann_path}: image {img.get('id')}"
        for key in ("id", "file_name"):
            if key not in img:
                raise InputError(f"{src}: expected key {key!r}")
        path = _resolve_image(root, img["file_name"], src)
        if "width" in img and "height" in img:
            w, h = int(img["width"]), int(img["height"])
        else:
            w, h = _image_size(path)
        sample = Sample(int(img["id"]), img["file_name"], path, w, h)
        line = img.get("seam_line_px")
        if line is not None:
            pts = np.asarray(line, dtype=np.float64)
            if pts.ndim != 2 or pts.shape[1] != 2 or not np.all(np.isfinite(pts)):
                raise InputError(f"{src}: seam_line_px: expected [[u, v], ...], got {line!r:.60}")
            sample.seam_line = pts.tolist()
        partly = img.get("partly_cleaned")
        if partly is not None:
            if not isinstance(partly, bool):
                raise InputError(f"{src}: partly_cleaned: expected true or false, got {partly!r}")
            sample.partly_cleaned = partly
        samples[int(img["id"])] = sample
    for ann in data["annotations"]:
        src = f"{ann_path}: annotation {ann.get('id')}"
        s = samples.get(int(ann.get("image_id", -1)))
        if s is None:
            raise InputError(
                f"{src}: image_id: expected an id from 'images', got {ann.get('image_id')!r}"
            )
        cid = ann.get("category_id")
        if cid not in cats:
            raise InputError(
                f"{src}: category_id: expected one of {sorted(cats)}, got {cid!r} (unknown category)"
            )
        _check_label(cats[cid], src, "category")
        seg = ann.get("segmentation")
        if isinstance(seg, dict):
            _check_rle(seg, s.height, s.width, src)
        elif isinstance(seg, list):
            _check_polygons(seg, s.height, s.width, src)
        else:
            raise InputError(
                f"{src}: segmentation: expected polygons or RLE, got {type(seg).__name__}"
            )
        s.instances.append(Instance(seg, int(ann.get("iscrowd", 0)), src))
        if "centerline_px" in ann:
            s.centerlines.append(ann["centerline_px"])
    return list(samples.values())


def _via_entries(data: dict[str, Any]) -> list[dict[str, Any]]:
    meta = data.get("_via_img_metadata", data)
    return [v for v in meta.values() if isinstance(v, dict) and "filename" in v]


def _read_via(root: Path, ann_path: Path, data: dict[str, Any]) -> list[Sample]:
    samples = []
    for k, entry in enumerate(_via_entries(data), start=1):
        src = f"{ann_path}: {entry['filename']}"
        path = _resolve_image(root, entry["filename"], src)
        w, h = _image_size(path)
        s = Sample(k, entry["filename"], path, w, h)
        regions = entry.get("regions") or []
        if isinstance(regions, dict):  # VIA 1.x exports regions as {"0": {...}}
            regions = list(regions.values())
        for r, region in enumerate(regions):
            rsrc = f"{src}: region {r}"
            shape = region.get("shape_attributes", {})
            attrs = region.get("region_attributes") or {}
            for key in ("name", "label", "class", "category", "type"):
                if key in attrs and attrs[key] not in ("", None):
                    value = attrs[key]
                    if isinstance(value, dict):  # VIA 2 checkbox/dropdown style
                        value = next((n for n, on in value.items() if on), "")
                    _check_label(value, rsrc, f"region_attributes.{key}")
                    break
            kind = shape.get("name")
            if kind in ("polygon", "polyline"):
                xs, ys = shape.get("all_points_x", []), shape.get("all_points_y", [])
                if len(xs) != len(ys):
                    raise InputError(f"{rsrc}: all_points_x/y: expected equal lengths")
                poly = [float(v) for xy in zip(xs, ys, strict=True) for v in xy]
            elif kind == "rect":
                x, y = float(shape["x"]), float(shape["y"])
                rw, rh = float(shape["width"]), float(shape["height"])
                poly = [x, y, x + rw, y, x + rw, y + rh, x, y + rh]
            else:
                raise InputError(
                    f"{rsrc}: shape_attributes.name: expected polygon or rect, got {kind!r}"
                )
            _check_polygons([poly], h, w, rsrc)
            s.instances.append(Instance([poly], 0, rsrc))
        samples.append(s)
    return samples


def _read_labelme(root: Path, files: list[Path]) -> list[Sample]:
    samples = []
    for k, jf in enumerate(sorted(files), start=1):
        data = _load_json(jf)
        src = str(jf)
        name = data.get("imagePath")
        if not name:
            raise InputError(f"{jf}: imagePath: expected the image's file name, got {name!r}")
        path = None
        for cand in (jf.parent / name, root / "images" / Path(name).name, root / Path(name).name):
            if cand.is_file():
                path = cand
                break
        if path is None:
            raise InputError(
                f"{jf}: imagePath names {name!r}, not found beside it or in {root}/images"
            )
        if "imageHeight" in data and "imageWidth" in data:
            w, h = int(data["imageWidth"]), int(data["imageHeight"])
        else:
            w, h = _image_size(path)
        s = Sample(k, Path(name).name, path, w, h)
        for i, shape in enumerate(data.get("shapes", [])):
            ssrc = f"{src}: shape {i}"
            _check_label(shape.get("label"), ssrc, "label")
            pts = shape.get("points") or []
            kind = shape.get("shape_type", "polygon")
            if kind == "rectangle" and len(pts) == 2:
                (x1, y1), (x2, y2) = pts
                pts = [[x1, y1], [x2, y1], [x2, y2], [x1, y2]]
            elif kind != "polygon":
                raise InputError(f"{ssrc}: shape_type: expected polygon or rectangle, got {kind!r}")
            poly = [float(v) for p in pts for v in p]
            _check_polygons([poly], h, w, ssrc)
            s.instances.append(Instance([poly], 0, ssrc))
        samples.append(s)
    return samples


def _load_json(path: Path) -> Any:
    try:
        return json.loads(path.read_text())
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError(f"{path}: expected JSON, could not parse it ({exc})") from None


def load_datasets(paths: list[str | os.PathLike[str]]) -> SeamDataset:
    """Several data sets as one (e.g. an engineer's labelled images plus a synthetic set),
    image ids renumbered in order; the first set's root names the whole."""
    if not paths:
        raise InputError("data: expected at least one data set directory, got none")
    sets = [load_dataset(p) for p in paths]
    if len(sets) == 1:
        return sets[0]
    samples: list[Sample] = []
    for ds in sets:
        for smp in ds.samples:
            samples.append(replace(smp, image_id=len(samples) + 1))
    formats = sorted({ds.format for ds in sets})
    return SeamDataset(sets[0].root, "+".join(formats), samples)


def load_dataset(path: str | os.PathLike[str]) -> SeamDataset:
    """Read a data set directory (or its annotation JSON); format detected from the content."""
    p = Path(path)
    if p.is_file():
        root, candidates = (p.parent, [p])
    elif p.is_dir():
        root, candidates = p, [p / n for n in ANNOTATION_FILES if (p / n).is_file()]
    else:
        raise InputError(f"{p}: data set not found (expected a directory with annotations.json)")
    for ann_path in candidates:
        data = _load_json(ann_path)
        if isinstance(data, dict) and "images" in data and "annotations" in data:
            return SeamDataset(root, "coco", _read_coco(root, ann_path, data))
        if isinstance(data, dict) and _via_entries(data):
            return SeamDataset(root, "via", _read_via(root, ann_path, data))
        if isinstance(data, dict) and "shapes" in data:
            return SeamDataset(root, "labelme", _read_labelme(root, [ann_path]))
        raise InputError(f"{ann_path}: expected COCO ('images'/'annotations'), VIA or LabelMe JSON")
    labelme = [f for d in (root, root / "annotations") if d.is_dir() for f in d.glob("*.json")]
    labelme = [f for f in labelme if '"shapes"' in f.read_text(errors="replace")[:100000]]
    if labelme:
        return SeamDataset(root, "labelme", _read_labelme(root, labelme))
    raise InputError(
        f"{p}: expected annotations.json (COCO or VIA) or LabelMe *.json files, found none"
    )
