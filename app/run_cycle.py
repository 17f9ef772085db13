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
        "path_rms_error_mm_mean": round(float(np.mean(rms)), 4) if rms else None,
        "path_rms_error_mm_max": round(float(np.max(rms)), 4) if rms else None,
        "seconds_per_corner": round(
            float(np.mean([c["timings_s"].get("total", 0.0) for c in corners])), 3
        )
        if corners
        else None,
    }


def run_station(
    config_path: Path, out_dir: Path, frames: int | None = None, fresh: bool = False
) -> dict[str, Any]:
    config = load_config(config_path, StationConfig)
    if frames is not None:
        if config.sim is None:
            raise InputError("--frames: only the simulated station has frames")
        if frames <= 0:
            raise InputError(f"--frames: expected a positive count, got {frames}")
        config = config.model_copy(update={"sim": config.sim.model_copy(update={"frames": frames})})
    digest = _config_digest(config_path, frames)
    done = {} if fresh else _previous(out_dir, digest)
    station = Station(config, config_path)
    reporter = RunReporter(out_dir)
    cycle = CleaningCycle(station, station.settings(), reporter)
    report: dict[str, Any] = {
        "config": str(config_path),
        "config_digest": digest,
        "station": config.name,
        "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "status": "running",
        "corners": [],
    }
    tasks = list(station.tasks())
    start = time.perf_counter()
    with station.connected():
        for task in tqdm(tasks, desc="corners", unit="corner", file=sys.stderr):
            if task.key in done:
                report["corners"].append(done[task.key])
                continue
            try:
                record = cycle.run_corner(task)
            except CycleFaultError as exc:
                report["status"] = f"stopped by a fault at {task.key}: {exc}"
                report["corners"].append(exc.record.to_dict())
                break
            report["corners"].append(record.to_dict())
            report["summary"] = summarise(report["corners"])
            reporter.write(report)  # after every corner: a crash keeps what was done
        else:
            report["status"] = "finished"
    report["wall_s"] = round(time.perf_counter() - start, 2)
    report["summary"] = summarise(report["corners"])
    reporter.write(report)
    return report
