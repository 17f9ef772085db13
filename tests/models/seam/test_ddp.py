"""DDP under torchrun (two CPU processes, gloo): the run finishes and rank 0 writes the files."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[3]
TINY = """max_steps: 2
batch_size: 1
refiner_batch: 2
detector: {min_size: 120, max_size: 160}
inference: {detector_max_side: 160}
"""


@pytest.mark.slow
def test_torchrun_two_processes(strip_set: Path, tmp_path: Path) -> None:
    cfg = tmp_path / "tiny.yaml"
    cfg.write_text(TINY)
    torchrun = Path(sys.executable).with_name("torchrun")
    cmd = [
        str(torchrun),
        "--nproc-per-node",
        "2",
        "-m",
        "app.cli",
        "train",
        "--data",
        str(strip_set),
        "--out",
        str(tmp_path / "run"),
        "--config",
        str(cfg),
        "--device",
        "cpu",
        "--threads",
        "1",
        "--no-progress",
    ]
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = subprocess.run(cmd, cwd=REPO, env=env, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    for name in ("checkpoint.pt", "model.pt", "metrics.json", "log.csv"):
        assert (tmp_path / "run" / name).is_file()
