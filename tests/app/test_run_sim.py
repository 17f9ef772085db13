"""End to end on the simulated station: config → cycle → report, and bad configs."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from app.cli import main

REPO = Path(__file__).resolve().parents[2]
SIM = REPO / "configs" / "station_sim.yaml"


def _config(tmp_path: Path, oracle: bool = True, **changes) -> Path:
    """The sim station config with ``changes`` (dotted keys; None deletes). ``oracle`` swaps
    the seam model for the renderer's true masks, so the test covers everything else."""
    data = yaml.safe_load(SIM.read_text())
    if oracle:
        data["segmenter"] = {"type": "oracle"}
    for dotted, value in changes.items():
        node = data
        *parents, last = dotted.split(".")
        for key in parents:
            node = node[key]
        if value is None:
            node.pop(last)
        else:
            node[last] = value
    (tmp_path / "configs").mkdir(exist_ok=True)
    path = tmp_path / "configs" / "station.yaml"
    path.write_text(yaml.safe_dump(data))
    # relative paths in the config resolve against the folder above configs/
    (tmp_path / "models").mkdir(exist_ok=True)
    link = tmp_path / "models" / "weights"
    if not link.exists():
        link.symlink_to(REPO / "models" / "weights")
    return path


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"robot.type": "kuka"}, "robot"),
        ({"robot.type": "ur_rtde"}, "host"),
        ({"cameras.fixed": {"type": "sim", "camera_file": "absent.yaml"}}, "absent.yaml"),
        ({"tool": {"type": "serial", "port": "/dev/ttyNOPE"}}, "/dev/ttyNOPE"),
        ({"cycle.max_passes": 0}, "cycle.max_passes"),
        ({"sim": None}, "sim"),
    ],
)
def test_bad_config_exits_2_naming_the_key(tmp_path, capsys, change, message) -> None:
    config = _config(tmp_path, **change)
    code = main(["run", "--config", str(config), "--out", str(tmp_path / "run")])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1 and message in err


def _check_report(out: Path) -> dict:
    report = json.loads((out / "report.json").read_text())
    assert len(report["corners"]) == 4
    for corner in report["corners"]:
        assert corner["status"] in ("clean", "flagged", "failed")
        assert set(corner) >= {"status", "clean", "passes", "timings_s"}
        for image in corner["images"]:
            assert (out / image).is_file()
    assert (out / "index.html").is_file()
    return report


def test_one_frame_is_cleaned_reported_and_resumed(tmp_path) -> None:
    config = _config(tmp_path, **{"sim.frames": 1})
    out = tmp_path / "run"
    assert main(["run", "--config", str(config), "--out", str(out)]) == 0
    report = _check_report(out)
    cleaned = [c for c in report["corners"] if c["passes"] > 0]
    assert cleaned, "no corner needed a pass: the sim frames always carry flash"
    assert all(c["clean"] for c in report["corners"]), report["summary"]
    assert report["summary"]["path_rms_error_mm_max"] < 0.5
    # the same run again finds every corner done and redoes none
    assert main(["run", "--config", str(config), "--out", str(out)]) == 0
    again = json.loads((out / "report.json").read_text())
    assert [c["timings_s"] for c in again["corners"]] == [c["timings_s"] for c in report["corners"]]


def test_the_shipped_seam_model_cleans_a_frame(tmp_path) -> None:
    if not (REPO / "models" / "weights" / "seam.pt").is_file():
        pytest.skip("models/weights/seam.pt not trained yet")
    config = _config(tmp_path, oracle=False, **{"sim.frames": 1})
    out = tmp_path / "run"
    assert main(["run", "--config", str(config), "--out", str(out)]) == 0
    report = _check_report(out)
    # How many corners the model gets clean is an acceptance figure (`make bench`, station);
    # here: the real model runs through the whole cycle without a fault.
    assert report["status"] == "finished"
    assert not any(c["status"] == "failed" for c in report["corners"]), report["summary"]
