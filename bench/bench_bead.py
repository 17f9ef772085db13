"""Bead benchmark: fresh synthetic clouds (segmentation, height, path, time) and the real scans.

  python -m bench.run_all --only bead      (or main(out_dir) from Python)

Synthetic: clouds from set seed 2026 (never used in training: those are 11 and 12), written as
binary PLY in metres and read back as a user's file would be. For each cloud, both segmenters
(the shipped PointNet and the classical geometric one) label every point; the plan is traced
from each. Metrics: per-point accuracy and mIoU; bead-height MAE (each centerline point
against the true height at the nearest true centerline point); path error (mean distance of
the centerline to the true centerline polyline) and coverage (mean distance of the true
centerline to ours, which also counts missing ends); seconds per cloud (read + segment +
plan + toolpath). One ~100,000-point cloud is timed end to end. Real scans: path length and
a picture each (out_dir/bead_real_*.png).
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

N_CLOUDS = 12
SET_SEED = 2026
WEIGHTS = "models/weights/bead.pt"


def _dense(polyline: np.ndarray, step: float = 0.1e-3) -> np.ndarray:
    seg = np.linalg.norm(np.diff(polyline, axis=0), axis=1)
    out = [polyline[:1]]
    for i, L in enumerate(seg):
        k = max(1, int(np.ceil(L / step)))
        t = np.arange(1, k + 1)[:, None] / k
        out.append(polyline[i] + t * (polyline[i + 1] - polyline[i]))
    return np.concatenate(out)


def path_metrics(
    pred: np.ndarray, height: np.ndarray, truth: np.ndarray, truth_h: np.ndarray
) -> dict[str, float]:
    d_pred, _ = cKDTree(_dense(truth)).query(pred)
    d_true, _ = cKDTree(_dense(pred)).query(truth)
    _, j = cKDTree(truth).query(pred)
    return {
        "path_error_mm": float(d_pred.mean() * 1e3),
        "coverage_error_mm": float(d_true.mean() * 1e3),
        "height_mae_mm": float(np.abs(height - truth_h[j]).mean() * 1e3),
    }


def _plan_timed(path: Path, method: str) -> tuple[Any, Any, np.ndarray, float]:
    from app.bead.io import load_cloud
    from app.bead.plan import PlanSettings, grinding_toolpath, thin_for_planning, trace_bead
    from app.bead.pointnet_numpy import segment_points  # what `seampath bead plan` runs

    t = time.perf_counter()
    cloud = load_cloud(path)
    labels, pf, _ = segment_points(thin_for_planning(cloud.points), weights=WEIGHTS, method=method)
    plan = trace_bead(pf.geometry, labels)
    tp = grinding_toolpath(plan, PlanSettings())
    return plan, tp, labels, time.perf_counter() - t


def main(out_dir: Path) -> dict[str, Any]:
    from app.bead.io import write_points
    from app.errors import NothingFoundError
    from datasets.synthetic.bead_scene import make_bead_scene
    from datasets.synthetic.bead_set import scene_seed
    from models.bead.evaluate import label_metrics

    out_dir = Path(out_dir)
    work = out_dir / "bead_clouds"
    work.mkdir(parents=True, exist_ok=True)
    methods = ["pointnet", "classical"] if Path(WEIGHTS).is_file() else ["classical"]
    rows: dict[str, list[dict[str, Any]]] = {m: [] for m in methods}
    for i in range(N_CLOUDS):
        scene = make_bead_scene(scene_seed(SET_SEED, i))
        path = work / f"{i:04d}.ply"
        write_points(path, scene.points)
        for m in methods:
            row: dict[str, Any] = {"cloud": i, "surface": scene.params["surface"]}
            try:
                plan, _, labels, secs = _plan_timed(path, m)
                if len(labels) != len(scene.labels):  # plan ran on a thinned cloud
                    from app.bead.pointnet_numpy import segment_points

                    labels, _, _ = segment_points(scene.points, weights=WEIGHTS, method=m)
                row.update(label_metrics(labels, scene.labels))
                row.update(
                    path_metrics(plan.centerline_m, plan.height_m, scene.centerline, scene.height)
                )
                row["seconds"] = secs
            except NothingFoundError as exc:
                row["error"] = str(exc)
            rows[m].append(row)

    def summary(rs: list[dict[str, Any]]) -> dict[str, Any]:
        ok = [r for r in rs if "error" not in r]
        keys = [
            "accuracy",
            "miou",
            "height_mae_mm",
            "path_error_mm",
            "coverage_error_mm",
            "seconds",
        ]
        out: dict[str, Any] = {k: float(np.mean([r[k] for r in ok])) if ok else None for k in keys}
        out["accuracy_min"] = float(min(r["accuracy"] for r in ok)) if ok else None
        out["height_mae_mm_median"] = (
            float(np.median([r["height_mae_mm"] for r in ok])) if ok else None
        )
        out["path_error_mm_median"] = (
            float(np.median([r["path_error_mm"] for r in ok])) if ok else None
        )
        out["failed"] = len(rs) - len(ok)
        return out

    def by_surface(rs: list[dict[str, Any]]) -> dict[str, Any]:
        ok = [r for r in rs if "error" not in r]
        kinds = sorted({r["surface"] for r in ok})
        out: dict[str, Any] = {
            k: {
                "clouds": len([r for r in ok if r["surface"] == k]),
                "height_mae_mm": float(
                    np.mean([r["height_mae_mm"] for r in ok if r["surface"] == k])
                ),
                "path_error_mm": float(
                    np.mean([r["path_error_mm"] for r in ok if r["surface"] == k])
                ),
            }
            for k in kinds
        }
        return out

    # The hidden set has planes, cylinders and saddles but no fillet corners: scored apart.
    no_fillet = {m: [r for r in rows[m] if r["surface"] != "fillet"] for m in methods}
    result: dict[str, Any] = {
        "synthetic": {
            "set_seed": SET_SEED,
            "clouds": N_CLOUDS,
            **{m: summary(rows[m]) for m in methods},
        },
        "synthetic_without_fillets": {m: summary(no_fillet[m]) for m in methods},
        "by_surface": {m: by_surface(rows[m]) for m in methods},
        "per_cloud": rows,
    }

    # ~100,000 points end to end (read + segment + plan + toolpath), the shipped segmenter.
    big = make_bead_scene(scene_seed(SET_SEED, 999), spacing_mm=0.26, patch_mm=82)
    bpath = work / "big.ply"
    write_points(bpath, big.points)
    _plan_timed(bpath, methods[0])  # warm imports
    times = []
    for m in methods:
        _, _, _, secs = _plan_timed(bpath, m)
        times.append({"method": m, "points": len(big.points), "seconds": round(secs, 3)})
    result["big_cloud"] = times

    real = (
        Path(__file__).resolve().parents[2]
        / "shared"
        / "external"
        / "weld_bead_pcd_steven_augmentus"
        / "data"
    )
    result["real_scans"] = []
    if real.is_dir():
        from app.bead.imaging import plan_picture
        from app.bead.io import load_cloud
        from app.bead.plan import trace_bead
        from app.bead.pointnet_numpy import segment_points

        for scan in sorted(real.rglob("*.pcd")):
            entry: dict[str, Any] = {"scan": f"{scan.parent.name}/{scan.name}"}
            for m in methods:
                cloud = load_cloud(scan)
                labels, pf, used = segment_points(cloud.points, weights=WEIGHTS, method=m)
                try:
                    plan = trace_bead(pf.geometry, labels)
                    entry[f"{m}_segmenter"] = used
                    entry[f"{m}_path_length_mm"] = round(plan.length_m * 1e3, 1)
                    entry[f"{m}_max_height_mm"] = round(float(plan.height_m.max()) * 1e3, 2)
                except NothingFoundError as exc:
                    plan = None
                    entry[f"{m}_error"] = str(exc)
                pic = out_dir / f"bead_real_{scan.stem}_{m}.png"
                plan_picture(
                    pic, pf.geometry, labels, plan, title=f"{scan.parent.name}/{scan.name} ({m})"
                )
                entry[f"{m}_picture"] = str(pic)
            result["real_scans"].append(entry)
    return result


if __name__ == "__main__":
    import json
    import sys

    print(json.dumps(main(Path(sys.argv[1] if len(sys.argv) > 1 else "bench/results")), indent=2))
