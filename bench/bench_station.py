"""The simulated station over 20 frames (80 corners), as `make demo` runs it: how many corners
end with no flash left, in how many passes, and how closely the executed cut follows the true
seam. Also the same run with the renderer's true masks (oracle), which isolates everything
downstream of segmentation."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import yaml

REPO = Path(__file__).resolve().parents[1]


def _run(config: dict[str, Any], out_dir: Path, name: str) -> dict[str, Any]:
    from app.run_cycle import run_station

    cfg_dir = out_dir / name / "configs"
    cfg_dir.mkdir(parents=True, exist_ok=True)
    path = cfg_dir / "station.yaml"
    path.write_text(yaml.safe_dump(config))
    (out_dir / name / "models").mkdir(exist_ok=True)
    weights = out_dir / name / "models" / "weights"
    if not weights.exists():
        weights.symlink_to(REPO / "models" / "weights")
    start = time.perf_counter()
    report = run_station(path, out_dir / name / "run", fresh=True)
    corners = report["corners"]
    return {
        **report["summary"],
        "all_clean_within_3_passes": all(c["clean"] and c["passes"] <= 3 for c in corners),
        "wall_s": round(time.perf_counter() - start, 1),
        "report": str(out_dir / name / "run" / "index.html"),
    }


def main(out_dir: Path) -> dict[str, Any]:
    config = yaml.safe_load((REPO / "configs" / "station_sim.yaml").read_text())
    result = {"model": _run(config, out_dir, "station_model")}
    config["segmenter"] = {"type": "oracle"}
    result["oracle"] = _run(config, out_dir, "station_oracle")
    return result
