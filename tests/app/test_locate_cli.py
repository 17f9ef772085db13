"""``seampath locate``: the JSON contract, bad input (exit 2) and nothing found (exit 3)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from app.cli import main
from app.io_utils import write_image
from calibration.camera_io import save_camera


@pytest.fixture(scope="module")
def scene(tmp_path_factory) -> dict:
    from datasets.synthetic.fixed_set import fixed_sample

    root = tmp_path_factory.mktemp("locate")
    _, camera, rendered, rec = fixed_sample(516, 0, table="plain")
    write_image(root / "scene.png", rendered.image)
    save_camera(root / "camera.yaml", camera)
    return {"root": root, "rec": rec, "camera": camera, "image": rendered.image}


def _run(capsys, *argv: str) -> tuple[int, str, str]:
    try:
        code = main(["locate", *argv])
    except SystemExit as exc:  # argparse usage errors
        code = int(exc.code or 0)
    out = capsys.readouterr()
    return code, out.out, out.err


def test_locate_prints_the_contract_json(scene, capsys, tmp_path: Path) -> None:
    root, rec = scene["root"], scene["rec"]
    out_file = tmp_path / "res" / "corner.json"
    overlay = tmp_path / "overlay.png"
    code, out, err = _run(
        capsys,
        str(root / "scene.png"),
        "--camera",
        str(root / "camera.yaml"),
        "--plane-z",
        str(rec["plane_z"]),
        "--out",
        str(out_file),
        "--overlay",
        str(overlay),
    )
    assert code == 0, err
    data = json.loads(out)
    assert set(data) >= {"corner_px", "corner_base_m", "seam_direction_base", "confidence"}
    err_mm = np.linalg.norm(np.array(data["corner_base_m"][:2]) - rec["corner_base_m"][:2]) * 1e3
    assert err_mm < 1.0
    assert data["corner_base_m"][2] == pytest.approx(rec["plane_z"], abs=1e-6)
    assert np.linalg.norm(data["seam_direction_base"]) == pytest.approx(1.0, abs=1e-5)
    assert 0.0 <= data["confidence"] <= 1.0
    assert json.loads(out_file.read_text()) == data
    assert overlay.stat().st_size > 1000


def _bad(capsys, *argv: str) -> str:
    code, _, err = _run(capsys, *argv)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "error" in lines[0]
    return lines[0]


def test_bad_images_exit_2(scene, capsys, tmp_path: Path) -> None:
    cam = str(scene["root"] / "camera.yaml")
    z = str(scene["rec"]["plane_z"])
    assert "not found" in _bad(
        capsys, str(tmp_path / "missing.png"), "--camera", cam, "--plane-z", z
    )
    (tmp_path / "empty.png").write_bytes(b"")
    assert "empty" in _bad(capsys, str(tmp_path / "empty.png"), "--camera", cam, "--plane-z", z)
    (tmp_path / "junk.png").write_bytes(b"not an image at all")
    assert "decode" in _bad(capsys, str(tmp_path / "junk.png"), "--camera", cam, "--plane-z", z)
    write_image(tmp_path / "small.png", scene["image"][::2, ::2])
    msg = _bad(capsys, str(tmp_path / "small.png"), "--camera", cam, "--plane-z", z)
    assert "1280x1024" in msg and "640x512" in msg


def _camera_dict(scene) -> dict:
    return yaml.safe_load((scene["root"] / "camera.yaml").read_text())


def test_bad_camera_files_exit_2(scene, capsys, tmp_path: Path) -> None:
    img = str(scene["root"] / "scene.png")
    z = str(scene["rec"]["plane_z"])
    data = _camera_dict(scene)
    del data["camera_matrix"]
    (tmp_path / "missing.yaml").write_text(yaml.safe_dump(data))
    assert "camera_matrix" in _bad(
        capsys, img, "--camera", str(tmp_path / "missing.yaml"), "--plane-z", z
    )
    data = _camera_dict(scene)
    data["distortion_coefficients"]["data"][0] = float("nan")
    (tmp_path / "nan.yaml").write_text(yaml.safe_dump(data))
    assert "finite" in _bad(capsys, img, "--camera", str(tmp_path / "nan.yaml"), "--plane-z", z)
    data = _camera_dict(scene)
    del data["base_from_camera"]
    (tmp_path / "nopose.yaml").write_text(yaml.safe_dump(data))
    assert "base_from_camera" in _bad(
        capsys, img, "--camera", str(tmp_path / "nopose.yaml"), "--plane-z", z
    )
    assert "not found" in _bad(capsys, img, "--camera", str(tmp_path / "none.yaml"), "--plane-z", z)


def test_bad_plane_exits_2(scene, capsys) -> None:
    img, cam = str(scene["root"] / "scene.png"), str(scene["root"] / "camera.yaml")
    assert "cannot reach" in _bad(capsys, img, "--camera", cam, "--plane-z", "3.0")
    assert "finite" in _bad(capsys, img, "--camera", cam, "--plane-z", "nan")
    assert "plane-z" in _bad(capsys, img, "--camera", cam, "--plane-z", "high")
    assert "--plane-z" in _bad(capsys, img, "--camera", cam)


def test_nothing_found_exits_3_with_json(scene, capsys, tmp_path: Path) -> None:
    rng = np.random.default_rng(3)
    blank = np.clip(150 + rng.normal(0, 2, scene["image"].shape), 0, 255).astype(np.uint8)
    write_image(tmp_path / "blank.png", blank)
    code, out, _ = _run(
        capsys,
        str(tmp_path / "blank.png"),
        "--camera",
        str(scene["root"] / "camera.yaml"),
        "--plane-z",
        str(scene["rec"]["plane_z"]),
    )
    assert code == 3
    assert "error" in json.loads(out)
