"""``seampath run``: load the station, run every corner, keep the run record on disk."""

from __future__ import annotations

import hashlib
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from app.config import load_config
from app.cycle import CleaningCycle, CycleFaultError
from app.errors import InputError
from app.report import RunReporter
from app.station import Station
from app.station_config import StationConfig


def _config_digest(path: Path, frames: int | None) -> str:
    return hashlib.sha256(path.read_bytes() + str(frames).encode()).hexdigest()[:16]


def _previous(out_dir: Path, digest: str) -> dict[str, dict[str, Any]]:
    """Finished corners of an earlier run of the same config into the same directory."""
    path = out_dir / "report.json"
    if not path.is_file():
        return {}
    try:
        old = json.loads(path.read_text())
    except json.JSONDecodeError:
        return {}
    if old.get("config_digest") != digest:
        return {}
    return {c["key"]: c for c in old.get("corners", []) if c.get("status") in ("clean", "flagged")}


def summarise(corners: list[dict[str, Any]]) -> dict[str, Any]:
    rms = [c["path_rms_error_mm"] for c in corners if c.get("path_rms_error_mm") is not None]
    rms = [r for r in rms if np.isfinite(r)]
    passes = [c["passes"] for c in corners]
    return {
        "corners": len(corners),
        "clean": sum(c["status"] == "clean" for c in corners),
        "flagged": sum(c["status"] == "flagged" for c in corners),
        "failed": sum(c["status"] == "failed" for c in corners),
        "no_flash_left": sum(bool(c.get("clean")) for c in corners),
        "max_passes": max(passes) if passes else 0,
        # how many corners took 0, 1, 2, ... passes (0: not cut)
        "passes_histogram": {str(k): passes.count(k) for k in sorted(set(passes))},
        "path_rms_error_mm_mean": round(float(np.mean(rms)), 4) if rms else None,
        "path_rms_error_mm_max": round(float(np.max(rms)), 4) if rms else None,
        "seconds_per_corner": round(
            float(np.mean([c["timings_s"].get("total", 0.0) for c in corners])), 3
        )
        if corners
        else None,
    }


def _apply_frames(config: StationConfig, frames: int | None) -> StationConfig:
    if frames is None:
        return config
    if config.sim is None:
        raise InputError("--frames: only the simulated station has frames")
    if frames <= 0:
        raise InputError(f"--frames: expected a positive count, got {frames}")
    return config.model_copy(update={"sim": config.sim.model_copy(update={"frames": frames})})


class _StationRunner:
    """A connected station and its cycle, running the corners of the frames it is given."""

    def __init__(self, config: StationConfig, config_path: Path, out_dir: Path) -> None:
        self.station = Station(config, config_path)
        self.reporter = RunReporter(out_dir)
        self.cycle = CleaningCycle(self.station, self.station.settings(), self.reporter)
        self._connection = self.station.connected()
        self._connection.__enter__()

    def close(self) -> None:
        self._connection.__exit__(None, None, None)

    def run(
        self, frame_ids: list[int] | None, done: dict[str, dict[str, Any]]
    ) -> tuple[list[dict[str, Any]], str | None]:
        """Corner records in order, and the fault that stopped them (None: all done)."""
        records: list[dict[str, Any]] = []
        for task in self.station.tasks(frame_ids):
            if task.key in done:
                records.append(done[task.key])
                continue
            try:
                records.append(self.cycle.run_corner(task).to_dict())
            except CycleFaultError as exc:
                records.append(exc.record.to_dict())
                return records, f"stopped by a fault at {task.key}: {exc}"
        return records, None


# One runner per worker process, built once by the pool's initializer.
_WORKER: _StationRunner | None = None


def _init_worker(config: StationConfig, config_path: Path, out_dir: Path) -> None:
    global _WORKER
    import cv2
    import torch

    torch.set_num_threads(1)  # one core per worker; the workers share the machine
    cv2.setNumThreads(1)  # likewise (and on a seam mask's small crops its pool costs time)
    _WORKER = _StationRunner(config, config_path, out_dir)


def _run_frame(
    frame_id: int, done: dict[str, dict[str, Any]]
) -> tuple[list[dict[str, Any]], str | None]:
    assert _WORKER is not None
    return _WORKER.run([frame_id], done)


def run_station(
    config_path: Path, out_dir: Path, frames: int | None = None, fresh: bool = False
) -> dict[str, Any]:
    config = _apply_frames(load_config(config_path, StationConfig), frames)
    digest = _config_digest(config_path, frames)
    done = {} if fresh else _previous(out_dir, digest)
    report: dict[str, Any] = {
        "config": str(config_path),
        "config_digest": digest,
        "station": config.name,
        "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "status": "running",
        "corners": [],
    }
    reporter = RunReporter(out_dir)
    start = time.perf_counter()
    workers = config.sim.workers if config.sim is not None else 1
    if workers <= 1 or config.sim is None or config.sim.frames == 1:
        fault = _run_in_process(config, config_path, out_dir, done, report, reporter)
    else:
        fault = _run_in_workers(config, config_path, out_dir, done, report, reporter, workers)
    report["status"] = fault or "finished"
    report["wall_s"] = round(time.perf_counter() - start, 2)
    report["summary"] = summarise(report["corners"])
    reporter.write(report)
    return report


def _publish(report: dict[str, Any], reporter: RunReporter, corners: list[dict[str, Any]]) -> None:
    """Write the report after every frame, so a crash keeps what was done."""
    report["corners"] = corners
    report["summary"] = summarise(corners)
    reporter.write(report)


def _run_in_process(
    config: StationConfig,
    config_path: Path,
    out_dir: Path,
    done: dict[str, dict[str, Any]],
    report: dict[str, Any],
    reporter: RunReporter,
) -> str | None:
    runner = _StationRunner(config, config_path, out_dir)
    try:
        frame_ids = list(range(config.sim.frames)) if config.sim is not None else [None]
        for frame_id in tqdm(frame_ids, desc="frames", unit="frame", file=sys.stderr):
            records, fault = runner.run(None if frame_id is None else [frame_id], done)
            _publish(report, reporter, report["corners"] + records)
            if fault:
                return fault
    finally:
        runner.close()
    return None


def _run_in_workers(
    config: StationConfig,
    config_path: Path,
    out_dir: Path,
    done: dict[str, dict[str, Any]],
    report: dict[str, Any],
    reporter: RunReporter,
    workers: int,
) -> str | None:
    """Simulated frames are independent worlds, so they run side by side, one per core.
    (A real station has one robot: its config has no ``sim:`` and never comes here.)"""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    assert config.sim is not None
    # Build and connect once here first, so a bad config or an absent device is reported as
    # such (exit 2), not as a worker that died.
    _StationRunner(config, config_path, out_dir).close()
    by_frame: dict[int, list[dict[str, Any]]] = {}
    fault: str | None = None
    pool = ProcessPoolExecutor(
        max_workers=workers,
        mp_context=multiprocessing.get_context("spawn"),  # no fork of a process using torch
        initializer=_init_worker,
        initargs=(config, config_path, out_dir),
    )
    try:
        futures = {pool.submit(_run_frame, f, done): f for f in range(config.sim.frames)}
        progress = tqdm(total=len(futures), desc="frames", unit="frame", file=sys.stderr)
        for future in as_completed(futures):
            records, frame_fault = future.result()
            by_frame[futures[future]] = records
            progress.update(1)
            _publish(report, reporter, [r for f in sorted(by_frame) for r in by_frame[f]])
            if frame_fault and fault is None:
                fault = frame_fault
                for other in futures:
                    other.cancel()
        progress.close()
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
    return fault
