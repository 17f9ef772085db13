"""`seampath bead segment` / `bead plan` through app.cli.main: contract, accuracy, bad inputs."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import cKDTree

from app.bead.io import write_points
from app.cli import main
from app.planning.urscript import check_urscript
from datasets.synthetic.bead_scene import make_bead_scene

WEIGHTS = Path(__file__).resolve().parents[3] / "models" / "weights" / "bead.pt"


@pytest.fixture(scope="module")
def scene_file(tmp_path_factory: pytest.TempPathFactory):
    scene = make_bead_scene(21, surface="cylinder", patch_mm=55)
    path = tmp_path_factory.mktemp("bead") / "cloud.ply"
    write_points(path, scene.points)
    return scene, path


def test_segment_classical_labels_every_point_in_order(scene_file, tmp_path: Path) -> None:
    scene, path = scene_file
    out = tmp_path / "labels.npy"
    assert main(["bead", "segment", str(path), "--method", "classical", "--out", str(out)]) == 0
    labels = np.load(out)
    assert labels.dtype == np.uint8 and labels.shape == scene.labels.shape
    assert (labels == scene.labels).mean() >= 0.97


@pytest.mark.skipif(not WEIGHTS.is_file(), reason="models/weights/bead.pt not trained yet")
def test_segment_with_the_shipped_pointnet(scene_file, tmp_path: Path) -> None:
    scene, path = scene_file
    out = tmp_path / "labels.npy"
    assert main(["bead", "segment", str(path), "--weights", str(WEIGHTS), "--out", str(out)]) == 0
    assert (np.load(out) == scene.labels).mean() >= 0.97


def test_plan_contract(scene_file, tmp_path: Path) -> None:
    scene, path = scene_file
    out = tmp_path / "plan.json"
    assert main(["bead", "plan", str(path), "--method", "classical", "--out", str(out)]) == 0
    plan = json.loads(out.read_text())
    cl = np.asarray(plan["centerline_m"])
    h = np.asarray(plan["height_m"])
    assert cl.ndim == 2 and cl.shape[1] == 3 and len(h) == len(cl) > 20
    assert plan["passes"] and all(len(p["poses"]) >= 2 for p in plan["passes"])
    # about one pass per 0.5 mm of bead
    assert len(plan["passes"]) == int(np.ceil(h.max() / 0.5e-3 - 1e-9))
    d, j = cKDTree(scene.centerline).query(cl)
    assert d.mean() < 0.8e-3
    assert np.abs(h - scene.height[j]).mean() < 0.1e-3
    script = (tmp_path / plan["urscript"]).read_text()
    assert check_urscript(script) == []
    assert (tmp_path / plan["picture"]).stat().st_size > 10000


def test_bad_inputs_exit_codes(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    np.save(tmp_path / "empty.npy", np.zeros((0, 3)))
    assert (
        main(["bead", "plan", str(tmp_path / "empty.npy"), "--out", str(tmp_path / "a.json")]) == 2
    )
    pts = make_bead_scene(4, patch_mm=40).points
    pts[10] = np.nan
    np.save(tmp_path / "nan.npy", pts)
    assert (
        main(["bead", "segment", str(tmp_path / "nan.npy"), "--out", str(tmp_path / "a.npy")]) == 2
    )
    assert "NaN" in capsys.readouterr().err
    write_points(tmp_path / "mm.ply", make_bead_scene(4, patch_mm=40).points * 1e3)
    code = main(
        [
            "bead",
            "plan",
            str(tmp_path / "mm.ply"),
            "--units",
            "m",
            "--out",
            str(tmp_path / "b.json"),
        ]
    )
    assert code == 2 and "units" in capsys.readouterr().err
    assert not (tmp_path / "a.json").exists() and not (tmp_path / "b.json").exists()


def test_no_bead_exits_3_without_a_toolpath(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rng = np.random.default_rng(0)
    uv = rng.uniform(-0.03, 0.03, (14000, 2))
    pts = np.column_stack([uv, 0.3 + rng.normal(0, 0.1e-3, len(uv))]) + np.array([0.5, 0.0, 0.0])
    write_points(tmp_path / "plate.ply", pts)
    out = tmp_path / "plan.json"
    assert (
        main(
            [
                "bead",
                "plan",
                str(tmp_path / "plate.ply"),
                "--method",
                "classical",
                "--out",
                str(out),
            ]
        )
        == 3
    )
    assert "error" in json.loads(capsys.readouterr().out)
    assert not out.exists() and not out.with_suffix(".script").exists()
