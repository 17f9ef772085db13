"""Run every benchmark and write bench/results/<name>.json plus a summary on stdout.

python -m bench.run_all [--only NAME ...] [--out bench/results]
"""

from __future__ import annotations

import argparse
import importlib
import json
import sys
import time
from pathlib import Path

# name -> module with main(out_dir: Path) -> dict. An explicit list, in pipeline order.
BENCHMARKS: dict[str, str] = {
    "locate": "bench.bench_locate",
    "path": "bench.bench_path",
    "segment": "bench.bench_segment",
    "segment_alt": "bench.bench_segment_alt",
    "segment_camera": "bench.bench_segment_camera",
    "segment_heldout": "bench.bench_segment_heldout",
    "robot": "bench.bench_robot",
    "station": "bench.bench_station",
    "calibration": "bench.bench_calibration",
    "bead": "bench.bench_bead",
}
# studies: run only when named with --only (longer, and not acceptance figures)
STUDIES: dict[str, str] = {
    "segment_quality": "bench.segment_quality",
    "segment_ceiling": "bench.segment_ceiling",
}
RUNNABLE = {**BENCHMARKS, **STUDIES}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--only", nargs="*", choices=sorted(RUNNABLE))
    parser.add_argument("--out", type=Path, default=Path("bench/results"))
    args = parser.parse_args(argv)
    names = args.only or list(BENCHMARKS)
    args.out.mkdir(parents=True, exist_ok=True)
    failed = []
    for name in names:
        try:
            module = importlib.import_module(RUNNABLE[name])
        except ModuleNotFoundError as exc:
            print(f"[{name}] not available: {exc}", file=sys.stderr)
            failed.append(name)
            continue
        start = time.perf_counter()
        print(f"[{name}] running ...", file=sys.stderr)
        result = module.main(args.out)
        result["bench_seconds"] = round(time.perf_counter() - start, 1)
        (args.out / f"{name}.json").write_text(json.dumps(result, indent=2) + "\n")
        print(json.dumps({name: result}, indent=2))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
