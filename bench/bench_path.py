"""Benchmark of the seam path: accuracy against true centerlines, speed, and the original
algorithm on the same masks.

  python -m bench.run_all --only path      (or: python -m bench.bench_path [OUT_DIR [FIGURES]])

Masks:
- ``synthetic``: 100 masks from app.vision.seam_synth (curved, wavy, any angle, 7-20 px wide,
  squeeze-out, breaks, loose blobs, cut by the border), 640x480, exact analytic centerlines.
- ``wrist``: masks of the team's wrist-camera renderer (datasets.synthetic.wrist_set), with
  its true centerlines, when that package is present (rendering takes ~1.5 s an image).
  Partly cleaned seams (the record's ``partly_cleaned``) are left out of the scores: their
  truth is the whole original seam while the mask holds only what is left of it, so no
  centerline of the mask can reach the truth's missing stretches. They are counted
  (``partly_cleaned_left_out``) and drawn on top of the ``n_wrist`` scored masks.
- ``alt``: ``n_alt`` masks of the independent second wrist renderer
  (datasets.synthetic.alt_wrist, written from the hidden set's description: wavy flash of
  varying width, long blobs of melt, squeeze-out at the outer corner, short breaks) with its
  true centerlines (the flash's wave, not the mask's middle), when that module is present
  (~0.4 s an image).
- ``described``: ``n_described`` masks made to the hidden set's own description and nothing
  more (app.vision.seam_synth.miter_seam: a miter at 3.2-4.8 px/mm, 2-5 mm wide, its width
  varying by up to 25 % and its centre wavy by up to 0.4 mm, at 10-60 mm wavelengths; no
  blobs, breaks or squeeze-out), area-coverage masks with exact centerlines.
- ``heldout``: ``n_heldout`` masks of the held-out wrist renderer (bench.heldout_wrist: a
  strip along the miter whose centre wavers and width varies, cut by the profile's edges),
  written apart from every other renderer here, with its true centerlines.

Errors are distances from the truth's points over the middle 90 % of its arc length to the
path (px): pooled mean and 95th percentile, the worst per-mask maximum, the share of masks
whose every such point is within 2 px; the endpoint error (the larger of the two ends'
distances); ``worst_masks``: the five masks whose path strays farthest (index, max px,
where), and with FIGURES > 0 that many of them drawn per set
(``OUT_DIR/path_worst_<set>_<index>.png``, bench/path_figures.py). ``ms`` is what the
path reports (wall clock of centerline_from_mask); CPU ms is measured alongside because
the benchmark machine is shared. ``wrist.cli``: the ``ms`` that
``seampath path`` reports, one process per mask, on the first ``n_cli`` wrist masks (the
first call of a process; seam_path warms itself up at import so that it carries no one-time
set-up). The original algorithm
(app.vision.path_literal: all pairs + index midpoints) takes about a second a mask, so it
runs on every ``literal_every``-th mask; the speed ratio is measured on exactly those masks,
in wall clock (``speed_ratio_median``, ours as reported in ``ms``) and in CPU time
(``speed_ratio_cpu_median``, both by time.process_time).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from app.vision.path_literal import literal_centerline
from app.vision.seam_path import centerline_from_mask
from app.vision.seam_synth import (
    SynthSeam,
    centerline_errors,
    miter_seam,
    point_to_polyline,
    random_seam,
)

SEED = 2026


def _middle(truth: np.ndarray, middle: float = 0.9) -> np.ndarray:
    seg = np.linalg.norm(np.diff(truth, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    lo, hi = (1 - middle) / 2 * s[-1], (1 + middle) / 2 * s[-1]
    out: np.ndarray = truth[(s >= lo) & (s <= hi)]
    return out


def _score(
    cases: list[tuple[np.ndarray, np.ndarray]],
    literal_every: int,
    tag: str = "",
    figures: int = 0,
    out_dir: Path | None = None,
) -> dict[str, Any]:
    import cv2

    # as ``seampath path`` runs it: OpenCV single-threaded (its pool costs more than it
    # shares out on a mask's crops); the renderers before and after keep their threads
    threads = cv2.getNumThreads()
    cv2.setNumThreads(1)
    try:
        return _score_masks(cases, literal_every, tag, figures, out_dir)
    finally:
        cv2.setNumThreads(threads)


def _score_masks(
    cases: list[tuple[np.ndarray, np.ndarray]],
    literal_every: int,
    tag: str,
    figures: int,
    out_dir: Path | None,
) -> dict[str, Any]:
    dists: list[np.ndarray] = []
    scored: list[tuple[int, np.ndarray, np.ndarray]] = []  # mask index, path, distances
    per_max: list[float] = []
    endpoint: list[float] = []
    ms: list[float] = []
    cpu_ms: list[float] = []
    failures = 0
    lit_d: list[np.ndarray] = []
    lit_s: list[float] = []
    lit_cpu_s: list[float] = []
    ours_s_same: list[float] = []
    ours_cpu_s_same: list[float] = []
    for k, (mask, truth) in enumerate(cases):
        c0 = time.process_time()
        try:
            seam = centerline_from_mask(mask)
        except Exception as exc:  # a benchmark counts failures, it does not stop on them
            failures += 1
            print(f"[path] mask {k}: {type(exc).__name__}: {exc}", file=sys.stderr)
            continue
        cpu_ms.append((time.process_time() - c0) * 1e3)
        ms.append(seam.ms)
        d = point_to_polyline(_middle(truth), seam.centerline_px)
        dists.append(d)
        scored.append((k, seam.centerline_px, d))
        per_max.append(float(d.max()))
        endpoint.append(centerline_errors(seam.centerline_px, truth)["endpoint"])
        if literal_every and k % literal_every == 0:
            c0 = time.process_time()
            t0 = time.perf_counter()
            lit = literal_centerline(mask)
            lit_s.append(time.perf_counter() - t0)
            lit_cpu_s.append(time.process_time() - c0)
            ours_s_same.append(seam.ms / 1e3)
            ours_cpu_s_same.append(cpu_ms[-1] / 1e3)
            lit_d.append(point_to_polyline(_middle(truth), lit))
    pooled = np.concatenate(dists) if dists else np.array([np.nan])
    out: dict[str, Any] = {
        "masks": len(cases),
        "failures": failures,
        "mean_px": round(float(pooled.mean()), 4),
        "p95_px": round(float(np.percentile(pooled, 95)), 4),
        "max_px_worst_mask": round(float(np.max(per_max)), 3),
        "max_px_median_mask": round(float(np.median(per_max)), 3),
        "share_masks_all_within_2px": round(float(np.mean(np.array(per_max) <= 2.0)), 3),
        "endpoint_px_median": round(float(np.median(endpoint)), 3),
        "endpoint_px_p95": round(float(np.percentile(endpoint, 95)), 3),
        "ms_median": round(float(np.median(ms)), 3),
        "ms_p95": round(float(np.percentile(ms, 95)), 3),
        "ms_max": round(float(np.max(ms)), 3),
        "cpu_ms_median": round(float(np.median(cpu_ms)), 3),
        "cpu_ms_p95": round(float(np.percentile(cpu_ms, 95)), 3),
    }
    # the masks whose path strays farthest from the truth: index (in this set's order),
    # max px, and where (the truth's point), to look at them (``figures``: PNGs of them)
    worst = sorted(scored, key=lambda r: -float(r[2].max()))[:5]
    out["worst_masks"] = [
        {
            "mask": k,
            "max_px": round(float(d.max()), 3),
            "at_px": np.round(_middle(cases[k][1])[int(np.argmax(d))], 1).tolist(),
        }
        for k, _, d in worst
    ]
    if figures and out_dir is not None:
        from bench.path_figures import write_worst

        for k, line, d in worst[:figures]:
            write_worst(out_dir, tag, k, cases[k][0], _middle(cases[k][1]), line, d)
    if lit_s:
        lp = np.concatenate(lit_d)
        out["original"] = {
            "masks": len(lit_s),
            "mean_px": round(float(lp.mean()), 4),
            "p95_px": round(float(np.percentile(lp, 95)), 4),
            "s_median": round(float(np.median(lit_s)), 3),
            "ours_ms_median_same_masks": round(float(np.median(ours_s_same)) * 1e3, 3),
            "speed_ratio_median": round(float(np.median(lit_s) / np.median(ours_s_same)), 1),
            # the same ratio in CPU time (process_time): steadier on a shared machine
            "cpu_s_median": round(float(np.median(lit_cpu_s)), 3),
            "ours_cpu_ms_median_same_masks": round(float(np.median(ours_cpu_s_same)) * 1e3, 3),
            "speed_ratio_cpu_median": round(
                float(np.median(lit_cpu_s) / np.median(ours_cpu_s_same)), 1
            ),
        }
    return out


def _drawn(
    make: Callable[[np.random.Generator], SynthSeam], n: int, rng: np.random.Generator
) -> list[tuple[np.ndarray, np.ndarray]]:
    return [(s.mask, s.centerline_px) for s in (make(rng) for _ in range(n))]


def synthetic_cases(n: int, seed: int = SEED) -> list[tuple[np.ndarray, np.ndarray]]:
    return _drawn(random_seam, n, np.random.default_rng(seed))


def described_cases(n: int, seed: int = SEED) -> list[tuple[np.ndarray, np.ndarray]]:
    return _drawn(miter_seam, n, np.random.default_rng([seed, 4]))


def wrist_cases(n: int, seed: int = SEED) -> tuple[list[tuple[np.ndarray, np.ndarray]], int]:
    """``n`` masks and true centerlines of the team's wrist renderer ([] when it is absent),
    and how many partly cleaned seams were drawn and left out on the way."""
    try:
        from datasets.synthetic.wrist_set import wrist_sample
    except ImportError:
        return [], 0
    out: list[tuple[np.ndarray, np.ndarray]] = []
    partly_cleaned = 0
    k = 0
    while len(out) < n and k < 3 * n:
        _, _, rec = wrist_sample(seed, k, negative=False)
        k += 1
        truth = np.asarray(rec["centerline_px"], dtype=np.float64)
        if rec["negative"] or len(truth) < 10:
            continue
        if rec.get("partly_cleaned", False):
            partly_cleaned += 1  # truth is the whole seam, the mask only what is left
            continue
        out.append((rec["mask"].astype(np.uint8) * 255, truth))
    return out, partly_cleaned


def alt_cases(n: int, seed: int = SEED) -> list[tuple[np.ndarray, np.ndarray]]:
    """``n`` masks and true centerlines of the independent alternative wrist renderer
    (datasets.synthetic.alt_wrist, a proxy for the hidden set; [] when it is absent)."""
    try:
        from datasets.synthetic.alt_wrist import alt_sample
    except ImportError:
        return []
    return _sampled_cases(alt_sample, n, seed)


def heldout_cases(n: int, seed: int = SEED) -> list[tuple[np.ndarray, np.ndarray]]:
    """``n`` masks and true centerlines of the held-out wrist renderer (bench.heldout_wrist,
    written from the hidden set's description apart from both training renderers)."""
    from bench.heldout_wrist import heldout_sample

    return _sampled_cases(heldout_sample, n, seed)


def _sampled_cases(
    sample: Callable[[int, int], tuple[np.ndarray, np.ndarray, dict[str, Any]]], n: int, seed: int
) -> list[tuple[np.ndarray, np.ndarray]]:
    """The first ``n`` images of a renderer's set ``seed`` that show a seam: (mask, truth)."""
    out: list[tuple[np.ndarray, np.ndarray]] = []
    k = 0
    while len(out) < n and k < 3 * n:
        _, mask, rec = sample(seed, k)
        k += 1
        truth = np.asarray(rec["centerline_px"], dtype=np.float64)
        if rec["negative"] or len(truth) < 10:
            continue
        out.append((mask.astype(np.uint8) * 255, truth))
    return out


def cli_ms(cases: list[tuple[np.ndarray, np.ndarray]], out_dir: Path, n: int = 5) -> dict[str, Any]:
    """``ms`` as ``seampath path`` reports it, one process per mask (the first call of a
    process: what a caller running the command per mask sees), on the first ``n`` masks."""
    import json
    import subprocess

    import cv2

    ms: list[float] = []
    for k, (mask, _) in enumerate(cases[:n]):
        png = out_dir / f"path_cli_{k}.png"
        cv2.imwrite(str(png), mask)
        run = subprocess.run(
            [sys.executable, "-m", "app.cli", "path", str(png)],
            capture_output=True,
            text=True,
            check=False,
        )
        if run.returncode == 0:
            ms.append(float(json.loads(run.stdout)["ms"]))
        png.unlink(missing_ok=True)
    if not ms:
        return {"masks": 0}
    return {
        "masks": len(ms),
        "ms_median": round(float(np.median(ms)), 3),
        "ms_max": round(float(np.max(ms)), 3),
    }


def main(
    out_dir: Path | str = "bench/results",
    n_synthetic: int = 100,
    n_wrist: int = 40,
    literal_every: int = 10,
    n_cli: int = 5,
    figures: int = 0,
    n_alt: int = 60,
    n_described: int = 100,
    n_heldout: int = 60,
) -> dict[str, Any]:
    """Run the benchmark; returns the figures (bench.run_all writes them as JSON).
    ``figures``: PNGs of that many worst masks of each set in ``out_dir``
    (bench/path_figures.py)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    result: dict[str, Any] = {"seed": SEED}
    t0 = time.perf_counter()
    result["synthetic"] = _score(
        synthetic_cases(n_synthetic), literal_every, "synthetic", figures, out_dir
    )
    result["synthetic"]["render_s"] = round(time.perf_counter() - t0, 1)
    if n_wrist > 0:
        t0 = time.perf_counter()
        cases, partly_cleaned = wrist_cases(n_wrist)
        if cases:
            result["wrist"] = _score(cases, literal_every, "wrist", figures, out_dir)
            result["wrist"]["partly_cleaned_left_out"] = partly_cleaned
            result["wrist"]["render_s"] = round(time.perf_counter() - t0, 1)
            if n_cli > 0:
                result["wrist"]["cli"] = cli_ms(cases, out_dir, n_cli)
        else:
            result["wrist"] = "datasets.synthetic.wrist_set not available"
    if n_alt > 0:
        t0 = time.perf_counter()
        alt = alt_cases(n_alt)
        if alt:
            result["alt"] = _score(alt, literal_every, "alt", figures, out_dir)
            result["alt"]["render_s"] = round(time.perf_counter() - t0, 1)
        else:
            result["alt"] = "datasets.synthetic.alt_wrist not available"
    if n_described > 0:
        t0 = time.perf_counter()
        result["described"] = _score(
            described_cases(n_described), literal_every, "described", figures, out_dir
        )
        result["described"]["render_s"] = round(time.perf_counter() - t0, 1)
    if n_heldout > 0:
        t0 = time.perf_counter()
        result["heldout"] = _score(
            heldout_cases(n_heldout), literal_every, "heldout", figures, out_dir
        )
        result["heldout"]["render_s"] = round(time.perf_counter() - t0, 1)
    return result


if __name__ == "__main__":
    import json

    # python -m bench.bench_path [OUT_DIR [FIGURES]]
    out = sys.argv[1] if len(sys.argv) > 1 else "bench/results"
    print(json.dumps(main(out, figures=int(sys.argv[2]) if len(sys.argv) > 2 else 0), indent=2))
