"""Run the cleaning cycle on a station.

  seampath run --config configs/station_sim.yaml --out runs/demo

Writes RUN_DIR/report.json (per corner: located corner, detections, path, passes, residual
flash, timings), overlay PNGs and index.html. A fault stops motion and the tool, says what
happened, keeps the record (exit 1); running again with the same --out resumes without redoing
finished corners (--fresh starts over).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--config", required=True, type=Path, help="station YAML")
    parser.add_argument("--out", type=Path, default=Path("runs/latest"), help="run directory")
    parser.add_argument("--frames", type=int, help="sim: override the number of frames")
    parser.add_argument("--fresh", action="store_true", help="ignore an earlier run record")


def run(args: argparse.Namespace) -> int:
    from app.run_cycle import run_station

    report = run_station(args.config, args.out, frames=args.frames, fresh=args.fresh)
    summary = report["summary"]
    print(
        f"{summary['corners']} corners: {summary['clean']} clean, {summary['flagged']} flagged, "
        f"{summary['failed']} failed; report: {args.out / 'index.html'}",
        file=sys.stderr,
    )
    return 0 if report["status"] == "finished" else 1
