"""Write a synthetic weld-bead data set: ``seampath synth bead OUT --n N --seed S``.

OUT/clouds/NNNN.ply          binary PLY, metres, points in a shuffled (camera-like) order
OUT/clouds/NNNN.labels.npy   uint8 per point, 1 = bead
OUT/truth.json               per cloud: files, centerline_m (on the part surface, ordered),
                             height_m and width_m per centerline point, scene parameters
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from app.io_utils import atomic_write, write_json
from datasets.synthetic.bead_scene import make_bead_scene


def scene_seed(seed: int, index: int) -> int:
    """Seed of cloud ``index`` in a set made with ``seed`` (so one cloud can be remade alone)."""
    return int(np.random.SeedSequence([seed, index]).generate_state(1)[0])


def write_bead_set(out: str | os.PathLike[str], n: int, seed: int) -> dict[str, Any]:
    """Write ``n`` clouds and their truth under ``out``; returns the truth dict."""
    from app.bead.io import write_points

    root = Path(out)
    (root / "clouds").mkdir(parents=True, exist_ok=True)
    clouds = []
    for i in range(n):
        scene = make_bead_scene(scene_seed(seed, i))
        name = f"clouds/{i:04d}.ply"
        lab = f"clouds/{i:04d}.labels.npy"
        write_points(root / name, scene.points)
        atomic_write(root / lab, lambda tmp, s=scene: np.save(tmp, s.labels))
        clouds.append(
            {
                "file": name,
                "labels": lab,
                "points": len(scene.points),
                "bead_points": int(scene.labels.sum()),
                "centerline_m": scene.centerline,
                "height_m": scene.height,
                "width_m": scene.width,
                "params": scene.params,
            }
        )
    truth = {"units": "m", "seed": seed, "n": n, "clouds": clouds}
    write_json(root / "truth.json", truth, indent=None)
    return truth
