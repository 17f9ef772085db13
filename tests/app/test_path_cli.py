"""`seampath path` through app.cli.main: JSON on success, exit 2 on bad input, 3 on no seam."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from app.cli import main
from app.vision.seam_synth import straight_seam


@pytest.fixture
def seam_png(tmp_path: Path) -> Path:
    path = tmp_path / "mask.png"
    cv2.imwrite(str(path), straight_seam((80.0, 100.0), (420.0, 300.0), 11.0).mask)
    return path


def test_path_prints_contract_json(seam_png: Path, tmp_path: Path, capsys) -> None:
    out = tmp_path / "out" / "path.json"
    assert main(["path", str(seam_png), "--out", str(out)]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert set(printed) >= {"centerline_px", "length_px", "ms", "width_px", "blobs_ignored"}
    line = np.asarray(printed["centerline_px"])
    assert line.shape[1] == 2 and len(line) > 300
    np.testing.assert_allclose(line[0], [80.0, 100.0], atol=1.0)
    np.testing.assert_allclose(line[-1], [420.0, 300.0], atol=1.0)
    assert printed["length_px"] == pytest.approx(np.hypot(340, 200), abs=1.5)
    assert 0 < printed["ms"] < 1000
    assert json.loads(out.read_text()) == printed


def _bad(tmp_path: Path, name: str, data: bytes | np.ndarray) -> Path:
    path = tmp_path / name
    if isinstance(data, bytes):
        path.write_bytes(data)
    else:
        cv2.imwrite(str(path), data)
    return path


@pytest.mark.parametrize(
    ("name", "make", "message"),
    [
        ("grey.png", lambda: (np.arange(4800) % 6 * 40).astype(np.uint8).reshape(60, 80), "levels"),
        ("empty.png", lambda: np.zeros((60, 80), np.uint8), "only the level 0"),
        ("mask.jpg", lambda: np.full((60, 80), 255, np.uint8), "not PNG"),
        ("text.png", lambda: b"not an image", "not PNG"),
        ("zero.png", lambda: b"", "empty"),
    ],
)
def test_bad_masks_exit_2_with_one_line(tmp_path: Path, capsys, name, make, message) -> None:
    path = _bad(tmp_path, name, make())
    assert main(["path", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and message in err and str(path) in err


def test_missing_file_exits_2(tmp_path: Path, capsys) -> None:
    assert main(["path", str(tmp_path / "nope.png")]) == 2
    assert "not found" in capsys.readouterr().err


def test_no_seam_exits_3_with_json_error(tmp_path: Path, capsys) -> None:
    mask = np.zeros((120, 160), np.uint8)
    mask[50:55, 60:64] = 255
    path = _bad(tmp_path, "speck.png", mask)
    assert main(["path", str(path)]) == 3
    assert "no seam" in json.loads(capsys.readouterr().out)["error"]
