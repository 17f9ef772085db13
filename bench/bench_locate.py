"""Corner locator benchmark: the robust locator and the thesis' literal method, side by side.

  python -m bench.run_all --only locate        (or: python -m bench.bench_locate OUT_DIR)

Renders 100 fresh plain-table and 100 cluttered-table scenes with the team renderer
(``datasets.synthetic.fixed_set``, seeds below, a randomised camera per image) once into
OUT_DIR/locate_cache/ (about 5 s per image on the 2-core machine; redone when the renderer's
sources change), then runs both locators on every image with ``--plane-z`` the true
profile height. Reported per table: located %, mean / median / max error (mm, on the plane,
located corners only), wrong corners (> 10 mm off: worse than none), ms per frame: CPU time
of the process with OpenCV on one thread (the one-core budget; on a shared machine wall time
is also given), the robust locator's including the top-view map of each image's camera.
Run with OMP_NUM_THREADS=1 so numpy's BLAS stays on one core too.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

N_SCENES = 100
SEEDS = {"plain": 7101, "cluttered": 7102}  # fresh: tests use other seeds
WRONG_MM = 10.0


def _renderer_hash() -> str:
    """Hash of the renderer's sources: a cache rendered by another version is redone."""
    import hashlib

    import datasets.synthetic as synth

    h = hashlib.sha256()
    for name in ("scene.py", "render.py", "cameras.py", "fixed_set.py"):
        h.update((Path(synth.__file__).parent / name).read_bytes())
    return h.hexdigest()[:16]


def _render_cache(root: Path, table: str, n: int, seed: int) -> Path:
    from datasets.synthetic.fixed_set import write_fixed_set

    d = root / table
    truth = d / "truth.json"
    stamp = d / "renderer.sha"
    version = _renderer_hash()
    if truth.is_file() and stamp.is_file() and stamp.read_text().strip() == version:
        data = json.loads(truth.read_text())
        if len(data["images"]) >= n and data.get("seed") == seed:
            return d
    write_fixed_set(d, n, seed, table=table, progress=False)
    stamp.write_text(version + "\n")
    return d


def _summary(
    errors: list[float | None], times_ms: list[float], cpu_ms: list[float]
) -> dict[str, Any]:
    found = np.array([e for e in errors if e is not None], dtype=np.float64)
    n = len(errors)
    return {
        "scenes": n,
        "located_pct": round(100.0 * len(found) / max(n, 1), 1),
        "mean_mm": round(float(found.mean()), 3) if found.size else None,
        "median_mm": round(float(np.median(found)), 3) if found.size else None,
        "max_mm": round(float(found.max()), 3) if found.size else None,
        "wrong_gt_10mm": int((found > WRONG_MM).sum()),
        "cpu_ms_per_frame_median": round(float(np.median(cpu_ms)), 1) if cpu_ms else None,
        "cpu_ms_per_frame_p95": round(float(np.percentile(cpu_ms, 95)), 1) if cpu_ms else None,
        "wall_ms_per_frame_median": round(float(np.median(times_ms)), 1) if times_ms else None,
    }


def evaluate(set_dir: Path, limit: int | None = None) -> dict[str, Any]:
    """Both locators on one rendered set; per-image rows and summaries."""
    import cv2

    from app.errors import NothingFoundError
    from app.vision import corner_topview
    from app.vision.corner_literal import locate_corner_literal
    from app.vision.corner_locator import locate_corner
    from calibration.camera_io import load_camera

    cv2.setNumThreads(1)  # one core
    truth = json.loads((set_dir / "truth.json").read_text())["images"][:limit]
    rows = []
    err_r: list[float | None] = []
    err_l: list[float | None] = []
    t_r: list[float] = []
    t_l: list[float] = []
    c_r: list[float] = []
    c_l: list[float] = []
    for rec in truth:
        image = cv2.imread(str(set_dir / rec["file"]), cv2.IMREAD_COLOR)
        camera = load_camera(set_dir / rec["camera"])
        z = float(rec["plane_z"])
        true_xy = np.asarray(rec["corner_base_m"][:2])
        row: dict[str, Any] = {"file": rec["file"], "colour": rec.get("colour")}
        corner_topview._CACHE.clear()  # each image's camera: count the map in its time
        t0, c0 = time.perf_counter(), time.process_time()
        try:
            res = locate_corner(image, camera, z)
            e: float | None = float(np.linalg.norm(res.corner_base_m[:2] - true_xy) * 1e3)
            row["robust_confidence"] = round(res.confidence, 3)
        except NothingFoundError as exc:
            e = None
            row["robust_error"] = str(exc)
        t_r.append(1e3 * (time.perf_counter() - t0))
        c_r.append(1e3 * (time.process_time() - c0))
        err_r.append(e)
        row["robust_mm"] = None if e is None else round(e, 3)
        t0, c0 = time.perf_counter(), time.process_time()
        try:
            lit = locate_corner_literal(image, camera, z)
            el: float | None = float(np.linalg.norm(lit.corner_base_m[:2] - true_xy) * 1e3)
        except NothingFoundError:
            el = None
        t_l.append(1e3 * (time.perf_counter() - t0))
        c_l.append(1e3 * (time.process_time() - c0))
        err_l.append(el)
        row["literal_mm"] = None if el is None else round(el, 3)
        rows.append(row)
    return {
        "robust": _summary(err_r, t_r, c_r),
        "literal": _summary(err_l, t_l, c_l),
        "rows": rows,
    }


def main(out_dir: Path | str, n: int = N_SCENES) -> dict[str, Any]:
    out = Path(out_dir)
    cache = out / "locate_cache"
    result: dict[str, Any] = {"n_per_table": n, "seeds": SEEDS, "renderer": _renderer_hash()}
    per_image: dict[str, Any] = {}
    for table, seed in SEEDS.items():
        d = _render_cache(cache, table, n, seed)
        ev = evaluate(d, limit=n)
        per_image[table] = ev.pop("rows")
        result[table] = ev
    (out / "locate_rows.json").write_text(json.dumps(per_image, indent=1) + "\n")
    return result


if __name__ == "__main__":
    print(json.dumps(main(Path(sys.argv[1] if len(sys.argv) > 1 else "bench/results")), indent=2))
