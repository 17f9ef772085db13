"""Measure render time for both station cameras.

    .venv/bin/python -m datasets.synthetic.timing [--n 5]

Prints JSON: median wall and CPU milliseconds per render for the fixed camera (1280x1024,
a fresh randomised camera each time, so ray generation is included, and again with the rays
cached) and the wrist camera (640x480, cached rays as in a data-set run or the station).
"""

from __future__ import annotations

import argparse
import json
import time
from typing import Any

import numpy as np

from datasets.synthetic.cameras import fixed_camera, wrist_camera, wrist_view_pose
from datasets.synthetic.render import render
from datasets.synthetic.scene import sample_scene


def measure(n: int = 5, seed: int = 0) -> dict[str, float]:
    walls: dict[str, list[float]] = {"fixed": [], "fixed_cached_rays": [], "wrist": []}
    cpus: dict[str, list[float]] = {k: [] for k in walls}

    def timed(key: str, *args: Any, **kwargs: Any) -> None:
        w0, c0 = time.perf_counter(), time.process_time()
        render(*args, **kwargs)
        walls[key].append((time.perf_counter() - w0) * 1e3)
        cpus[key].append((time.process_time() - c0) * 1e3)

    wcam = wrist_camera()
    for k in range(n):
        rng = np.random.default_rng([seed, k])
        scene = sample_scene(rng, cluttered=k % 2 == 1)
        cam = fixed_camera(rng)
        timed("fixed", scene, cam, cam.base_from_camera, rng=rng)
        timed("fixed_cached_rays", scene, cam, cam.base_from_camera, rng=rng)
        T = wrist_view_pose(scene, scene.target_corner, rng, camera=wcam)
        render(scene, wcam, T)  # the first wrist render fills the ray cache
        timed("wrist", scene, wcam, T, rng=rng)
    out: dict[str, float] = {}
    for key in walls:
        out[f"{key}_ms_wall"] = round(float(np.median(walls[key])), 1)
        out[f"{key}_ms_cpu"] = round(float(np.median(cpus[key])), 1)
    out["renders_each"] = n
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=5)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    print(json.dumps(measure(args.n, args.seed)))


if __name__ == "__main__":
    main()
