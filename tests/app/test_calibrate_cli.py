"""`seampath calibrate ...` through app.cli.main: exit codes, files written or not, JSON out."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest

from app.cli import main
from calibration.camera_io import load_camera, save_camera
from calibration.capture import SimWristCamera, SimWristRobot, capture_views, default_station
from calibration.handeye import pose_list
from calibration.point_set import transform_error
from calibration.se3 import invert, look_at, transform_points

LEFT = [f"left{i:02d}.jpg" for i in [*range(1, 10), 11, 12, 13, 14]]


def _run(capsys: pytest.CaptureFixture[str], argv: list[str]) -> tuple[int, Any, str]:
    code = main(argv)
    captured = capsys.readouterr()
    out = json.loads(captured.out) if code in (0, 3) and captured.out.strip() else None
    return code, out, captured.err


@pytest.fixture(scope="module")
def station_capture(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, Any]:
    """A simulated hand-eye capture: 10 rendered views, poses.json, and an intrinsics file."""
    folder = tmp_path_factory.mktemp("handeye")
    station = default_station(seed=21)
    station.supersample = 2
    robot = SimWristRobot(np.random.default_rng(5))
    targets = [{"tcp_pose": pose_list(T)} for T in station.targets(10)]
    poses = capture_views(robot, SimWristCamera(station, robot), targets, folder, settle_s=0.0)
    intrinsics = folder / "wrist.yaml"
    save_camera(intrinsics, dataclasses.replace(station.camera, flange_from_camera=None))
    return poses, intrinsics, station


def test_intrinsics_on_the_opencv_sample(
    external: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    folder = external / "opencv_calib_left_images" / "images"
    blank = tmp_path / "blank.png"
    cv2.imwrite(str(blank), np.full((480, 640), 128, np.uint8))
    out = tmp_path / "left.yaml"
    argv = ["calibrate", "intrinsics", *[str(folder / n) for n in LEFT], str(blank)]
    argv += [
        "--board",
        "9x6",
        "--square",
        "0.025",
        "--flags",
        "FIX_ASPECT_RATIO",
        "--out",
        str(out),
    ]
    code, result, _ = _run(capsys, argv)
    assert code == 0
    assert result["fx"] == pytest.approx(535.9157, rel=5e-3)
    assert result["fy"] == pytest.approx(535.9157, rel=5e-3)
    assert result["cx"] == pytest.approx(342.2832, rel=5e-3)
    assert result["cy"] == pytest.approx(235.5708, rel=5e-3)
    assert result["rms_px"] == pytest.approx(0.39259, rel=5e-3)
    assert result["rejected"] == [str(blank)]
    camera = load_camera(out)
    assert camera.fx == pytest.approx(result["fx"]) and camera.size == (640, 480)
    coverage = cv2.imread(result["coverage_png"])
    assert coverage is not None and coverage.shape == (480, 640, 3)


def test_intrinsics_without_any_board_exits_2_and_writes_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    paths = []
    for i in range(4):
        p = tmp_path / f"empty{i}.png"
        cv2.imwrite(str(p), np.full((480, 640), 60 * i, np.uint8))
        paths.append(str(p))
    out = tmp_path / "cam.yaml"
    argv = ["calibrate", "intrinsics", *paths, "--board", "9x6", "--square", "0.025"]
    code, _, err = _run(capsys, [*argv, "--out", str(out)])
    assert code == 2
    assert "at least 3 views" in err and err.count("\n") == 1
    assert not out.exists() and not (tmp_path / "cam.coverage.png").exists()


@pytest.mark.parametrize(
    ("extra", "match"),
    [
        (["--board", "9by6", "--square", "0.025"], "--board"),
        (["--board", "9x6", "--square", "-1"], "square"),
        (["--board", "9x6", "--square", "0.025", "--flags", "BOGUS"], "--flags"),
    ],
)
def test_intrinsics_bad_arguments_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], extra: list[str], match: str
) -> None:
    image = tmp_path / "a.png"
    cv2.imwrite(str(image), np.zeros((48, 64), np.uint8))
    code, _, err = _run(
        capsys, ["calibrate", "intrinsics", str(image), *extra, "--out", str(tmp_path / "c.yaml")]
    )
    assert code == 2 and match in err
    assert not (tmp_path / "c.yaml").exists()


def test_missing_image_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["calibrate", "intrinsics", str(tmp_path / "nope.png"), "--board", "9x6"]
    code, _, err = _run(capsys, [*argv, "--square", "0.025", "--out", str(tmp_path / "c.yaml")])
    assert code == 2 and "nope.png" in err


def test_handeye_on_a_simulated_capture(
    station_capture: tuple[Path, Path, Any], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    poses, intrinsics, station = station_capture
    out = tmp_path / "wrist.yaml"
    argv = ["calibrate", "handeye", str(poses), "--camera", str(intrinsics)]
    code, result, err = _run(
        capsys, [*argv, "--board", "9x6", "--square", "0.02", "--out", str(out)]
    )
    assert code == 0, err
    assert result["chosen"] == "refined"
    assert set(result["methods"]) >= {"tsai", "park", "horaud", "andreff", "daniilidis"}
    X = load_camera(out).flange_from_camera
    assert X is not None
    deg, m = transform_error(X, station.flange_from_camera)
    assert deg < 0.2 and m < 1e-3
    # One named method can be written instead.
    code, result, _ = _run(
        capsys, [*argv, "--board", "9x6", "--square", "0.02", "--out", str(out), "--method", "tsai"]
    )
    assert code == 0 and result["written"] == "tsai"


def _pose_file(poses: Path, tmp_path: Path, data: dict[str, Any]) -> Path:
    path = tmp_path / "poses.json"
    for key in ("views", "images"):
        for item in data.get(key, []):
            name = item["image"] if isinstance(item, dict) else item
            target = tmp_path / name
            if not target.exists() and (poses.parent / name).exists():
                target.symlink_to(poses.parent / name)
    path.write_text(json.dumps(data))
    return path


@pytest.mark.parametrize("case", ["count", "malformed", "translation_only", "too_few"])
def test_handeye_bad_input_exits_2_and_writes_nothing(
    station_capture: tuple[Path, Path, Any],
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    case: str,
) -> None:
    poses, intrinsics, _ = station_capture
    views = json.loads(poses.read_text())["views"]
    if case == "count":
        data: dict[str, Any] = {
            "images": [v["image"] for v in views],
            "base_from_flange": [v["base_from_flange"] for v in views[:-1]],
        }
        match = "poses for"
    elif case == "malformed":
        data = {"views": [{"image": views[0]["image"], "base_from_flange": [0, 1]}]}
        match = r"views[0].base_from_flange"
    elif case == "translation_only":
        # Every pose given the first view's rotation: the robot's poses no longer rotate.
        data = {
            "views": [
                {
                    **v,
                    "base_from_flange": v["base_from_flange"][:3]
                    + views[0]["base_from_flange"][3:],
                }
                for v in views
            ]
        }
        match = "pure translation"
    else:
        data = {"views": views[:2]}
        match = "at least 3"
    path = _pose_file(poses, tmp_path, data)
    out = tmp_path / "out.yaml"
    argv = ["calibrate", "handeye", str(path), "--camera", str(intrinsics)]
    code, _, err = _run(capsys, [*argv, "--board", "9x6", "--square", "0.02", "--out", str(out)])
    assert code == 2 and match in err and str(path) in err, err
    assert err.count("\n") == 1
    assert not out.exists()


def test_fixed_with_touched_points(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    station = default_station()
    camera = dataclasses.replace(station.camera, flange_from_camera=None, name="fixed")
    save_camera(tmp_path / "intr.yaml", camera)
    base_from_camera = look_at([0.5, -0.5, 0.6], [0.45, -0.1, 0.0], up=[0.0, 1.0, 0.0])
    rng = np.random.default_rng(0)
    base = rng.uniform([0.3, -0.3, 0.0], [0.6, 0.1, 0.1], (6, 3))
    cam = transform_points(invert(base_from_camera), base)
    pairs = [{"base": b.tolist(), "camera": c.tolist()} for b, c in zip(base, cam, strict=True)]
    (tmp_path / "pairs.yaml").write_text(json.dumps({"point_pairs": pairs}))
    out = tmp_path / "fixed.yaml"
    argv = [
        "calibrate",
        "fixed",
        str(tmp_path / "pairs.yaml"),
        "--camera",
        str(tmp_path / "intr.yaml"),
    ]
    code, result, err = _run(capsys, [*argv, "--out", str(out)])
    assert code == 0, err
    written = load_camera(out).base_from_camera
    assert written is not None and np.allclose(written, base_from_camera, atol=1e-9)
    assert result["method"] == "point_pairs_3d"

    # Collinear points: exit 2, nothing written.
    line = [{"base": [0.1 * i, 0, 0], "camera": [0.1 * i, 0, 1]} for i in range(4)]
    (tmp_path / "line.yaml").write_text(json.dumps({"point_pairs": line}))
    out2 = tmp_path / "line_out.yaml"
    argv = [
        "calibrate",
        "fixed",
        str(tmp_path / "line.yaml"),
        "--camera",
        str(tmp_path / "intr.yaml"),
    ]
    code, _, err = _run(capsys, [*argv, "--out", str(out2)])
    assert code == 2 and "collinear" in err and not out2.exists()


def test_pointset_on_the_weldment_clouds(
    external: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    folder = external / "icp_weldment_clouds_thillRobot" / "pcd"
    spec = {
        "camera_cloud": str(folder / "rect_block_02_blndr.pcd"),
        "base_cloud": str(folder / "rect_block_02_dx100_dy50_rz30_blndr.pcd"),
    }
    (tmp_path / "clouds.yaml").write_text(json.dumps(spec))
    save_camera(
        tmp_path / "intr.yaml",
        dataclasses.replace(default_station().camera, flange_from_camera=None),
    )
    out = tmp_path / "depth.yaml"
    argv = [
        "calibrate",
        "pointset",
        str(tmp_path / "clouds.yaml"),
        "--camera",
        str(tmp_path / "intr.yaml"),
    ]
    code, result, err = _run(capsys, [*argv, "--out", str(out)])
    assert code == 0, err
    T = np.array(result["base_from_camera"])
    assert T[:3, 3] == pytest.approx([0.100, 0.050, 0.0], abs=1e-3)
    assert np.degrees(np.arctan2(T[1, 0], T[0, 0])) == pytest.approx(30.0, abs=0.1)
    # --mount wrist without the flange pose: exit 2, nothing written.
    out2 = tmp_path / "wrist.yaml"
    code, _, err = _run(capsys, [*argv, "--out", str(out2), "--mount", "wrist"])
    assert code == 2 and "base_from_flange" in err and not out2.exists()


def test_fixed_with_board_views(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from calibration.boards import Chessboard, pixel_grid_rays, render_chessboard
    from calibration.se3 import make_transform, rotvec_to_matrix

    camera = dataclasses.replace(default_station().camera, flange_from_camera=None, name="fixed")
    save_camera(tmp_path / "intr.yaml", camera)
    base_from_camera = look_at([0.45, -0.35, 0.45], [0.42, -0.1, 0.0], up=[0.0, 1.0, 0.0])
    board = Chessboard(9, 6, 0.02)
    poses = [
        make_transform(rotvec_to_matrix([np.pi, 0, 0.1]), [0.35, -0.15, 0.0]),
        make_transform(rotvec_to_matrix([np.pi, 0, -0.3]), [0.42, -0.1, 0.0]),
        make_transform(rotvec_to_matrix([np.pi + 0.3, 0.1, 0.0]), [0.38, -0.12, 0.03]),
    ]
    views = []
    rays = pixel_grid_rays(camera, 2)
    for i, T in enumerate(poses):
        image = render_chessboard(
            camera, invert(base_from_camera) @ T, board, supersample=2, rays=rays
        )
        cv2.imwrite(str(tmp_path / f"fixed_{i}.png"), image)
        views.append({"image": f"fixed_{i}.png", "base_from_board": pose_list(T)})
    views.append({"image": "blank.png", "base_from_board": pose_list(poses[0])})
    cv2.imwrite(str(tmp_path / "blank.png"), np.full((480, 640), 100, np.uint8))
    (tmp_path / "views.yaml").write_text(json.dumps({"board_views": views}))
    out = tmp_path / "fixed.yaml"
    argv = [
        "calibrate",
        "fixed",
        str(tmp_path / "views.yaml"),
        "--camera",
        str(tmp_path / "intr.yaml"),
    ]
    argv += ["--board", "9x6", "--square", "0.02", "--out", str(out)]
    code, result, err = _run(capsys, argv)
    assert code == 0, err
    assert result["rejected"] == [str(tmp_path / "blank.png")]
    written = load_camera(out).base_from_camera
    assert written is not None
    deg, m = transform_error(written, base_from_camera)
    assert deg < 0.05 and m < 1e-3


def test_intrinsics_with_a_charuco_board(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from calibration.boards import CharucoBoard, render_charuco

    board = CharucoBoard(7, 5, 0.03, 0.022)
    K = np.array([[700.0, 0, 325.0], [0, 700.0, 236.0], [0, 0, 1]])
    centre = np.array([0.105, 0.075, 0.0])
    paths = []
    for i, (dx, dy) in enumerate([(0, 0), (0.12, 0), (-0.1, 0.08), (0, -0.12), (0.09, 0.09)]):
        eye = centre + np.array([dx, dy, -0.32])
        camera_from_board = invert(look_at(eye, centre, up=[0.3 * i, -1.0, 0.0]))
        path = tmp_path / f"charuco{i}.png"
        cv2.imwrite(str(path), render_charuco(board, K, camera_from_board, (640, 480)))
        paths.append(str(path))
    out = tmp_path / "c.yaml"
    argv = ["calibrate", "intrinsics", *paths, "--charuco", "7x5", "--square", "0.03"]
    code, _, err = _run(capsys, [*argv, "--out", str(out)])
    assert code == 2 and "--marker" in err and not out.exists()
    argv += ["--marker", "0.022", "--flags", "ZERO_TANGENT_DIST", "FIX_K3", "--out", str(out)]
    code, result, err = _run(capsys, argv)
    assert code == 0, err
    assert result["fx"] == pytest.approx(700.0, rel=5e-3)
    assert load_camera(out).fx == pytest.approx(result["fx"])
