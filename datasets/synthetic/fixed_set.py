"""Fixed-camera data set: overview images of a frame corner with the locator's truth.

Layout (contract in DESIGN.md)::

    OUT/images/000000.png ...
    OUT/camera.yaml                 the first image's camera (all of them when not varied)
    OUT/cameras/000000.yaml ...     per-image cameras, when the camera varies per image
    OUT/truth.json                  {"images": [{"file", "camera", "corner_base_m", "corner_px",
                                      "seam_direction_base", "plane_z", "cluttered", ...}]}

Each image is drawn from its own generator ``default_rng([seed, index])``, so image k is the
same whatever ``n`` is.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from app.errors import InputError
from app.io_utils import write_image, write_json
from calibration.camera_io import save_camera
from datasets.synthetic.cameras import fixed_camera
from datasets.synthetic.render import render
from datasets.synthetic.scene import FrameScene, sample_scene

TABLES = ("mixed", "plain", "cluttered")


def check_out_dir(out: str | os.PathLike[str]) -> Path:
    path = Path(out)
    if path.exists() and not path.is_dir():
        raise InputError(f"{path}: expected an output directory, got an existing file")
    return path


def is_cluttered(table: str, index: int) -> bool:
    """Whether image ``index`` of a set with table choice ``table`` has a cluttered table."""
    if table not in TABLES:
        raise InputError(f"table: expected one of {', '.join(TABLES)}, got {table!r}")
    return {"mixed": index % 2 == 1, "plain": False, "cluttered": True}[table]


def fixed_sample(
    seed: int, index: int, *, clean: bool = False, table: str = "mixed", vary_camera: bool = True
) -> tuple[FrameScene, Any, Any, dict[str, Any]]:
    """Scene, camera, rendering and truth record of image ``index`` of a set."""
    cluttered = is_cluttered(table, index)
    rng = np.random.default_rng([seed, index])
    scene = sample_scene(rng, cluttered=cluttered, clean=clean)
    camera = fixed_camera(rng if vary_camera else None)
    rendered = render(scene, camera, camera.base_from_camera, rng=rng)
    i = scene.target_corner
    truth = scene.corner_truth(i)
    corner_px = camera.project_base(truth.outer_vertex_base)
    record: dict[str, Any] = {
        "corner_base_m": truth.outer_vertex_base.tolist(),
        "corner_px": corner_px.tolist(),
        "inner_vertex_base_m": truth.inner_vertex_base.tolist(),
        "inner_px": camera.project_base(truth.inner_vertex_base).tolist(),
        "seam_direction_base": truth.seam_direction_base.tolist(),
        "plane_z": scene.profile_height,
        "cluttered": cluttered,
        "profile_width_m": scene.profile_width,
        "profile_height_m": scene.profile_height,
        "outer_size_m": list(scene.outer_size),
        "colour": scene.colour,
        "corner_index": i,
        "flash_present": truth.flash_present,
        "base_from_frame": scene.base_from_frame.tolist(),
        "other_corners_px": [
            camera.project_base(scene.corner_truth(k).outer_vertex_base).tolist()
            for k in range(4)
            if k != i
        ],
    }
    return scene, camera, rendered, record


def write_fixed_set(
    out: str | os.PathLike[str],
    n: int,
    seed: int,
    clean: bool = False,
    *,
    table: str = "mixed",
    vary_camera: bool = True,
    progress: bool = True,
) -> Path:
    """Write ``n`` fixed-camera scenes to ``out``; returns the truth file's path."""
    from tqdm import tqdm

    root = check_out_dir(out)
    is_cluttered(table, 0)  # reject a bad choice before any work
    if n <= 0:
        raise InputError(f"n: expected a positive count, got {n}")
    records = []
    for k in tqdm(range(n), desc="synth fixed", unit="img", disable=not progress):
        _, camera, rendered, record = fixed_sample(
            seed, k, clean=clean, table=table, vary_camera=vary_camera
        )
        stem = f"{k:06d}"
        write_image(root / "images" / f"{stem}.png", rendered.image)
        if k == 0:
            save_camera(root / "camera.yaml", camera)
        if vary_camera:
            save_camera(root / "cameras" / f"{stem}.yaml", camera)
            cam_file = f"cameras/{stem}.yaml"
        else:
            cam_file = "camera.yaml"
        records.append({"file": f"images/{stem}.png", "camera": cam_file, **record})
    return write_json(
        root / "truth.json",
        {
            "seed": seed,
            "clean": clean,
            "table": table,
            "vary_camera": vary_camera,
            "images": records,
        },
    )
