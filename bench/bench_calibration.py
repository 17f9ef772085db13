"""Calibration benchmark: every figure issue 6 asks for, measured, with the seconds each took.

  python -m bench.run_all --only calibration        (or: python -m bench.bench_calibration OUT)

- OpenCV's left*.jpg sample against its stored result (fx, fy, cx, cy, RMS; % error);
- OpenCV's exact hand-eye regression case (max |X - X_true| per method);
- noisy simulated hand-eye: 25 stations, corner noise 0.2 and 0.5 px, pose noise 0.1 mm /
  0.05 deg per axis, ``trials`` seeds; rotation/translation errors per method (mean, p95, max);
- an end-to-end rendered capture (images → corner detection → hand-eye) on the sim station;
- the thillRobot weldment block: global registration + ICP against the known move.

External parts are skipped (reported as such) when ../shared/external is absent.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]
EXTERNAL = REPO.parent / "shared" / "external"
STORED = {
    "fx": 535.91573396,
    "fy": 535.91573396,
    "cx": 342.28315473,
    "cy": 235.57082910,
    "rms": 0.39259099,
}


def _opencv_intrinsics() -> dict[str, Any]:
    import cv2

    from calibration.boards import Chessboard
    from calibration.intrinsics import calibrate_intrinsics, parse_flags

    folder = EXTERNAL / "opencv_calib_left_images" / "images"
    names = [f"left{i:02d}.jpg" for i in [*range(1, 10), 11, 12, 13, 14]]
    images = [(n, cv2.imread(str(folder / n), cv2.IMREAD_GRAYSCALE)) for n in names]
    result = calibrate_intrinsics(
        images, Chessboard(9, 6, 0.025), parse_flags(["FIX_ASPECT_RATIO"])
    )
    got = {
        "fx": result.camera.fx,
        "fy": result.camera.fy,
        "cx": result.camera.cx,
        "cy": result.camera.cy,
        "rms": result.rms_px,
    }
    return {
        "flags": ["FIX_ASPECT_RATIO"],
        "measured": got,
        "stored": STORED,
        "error_percent": {k: 100.0 * abs(got[k] - STORED[k]) / STORED[k] for k in got},
        "rejected": result.rejected,
    }


def _regression() -> dict[str, Any]:
    from calibration.handeye import solve_hand_eye
    from calibration.se3 import make_transform

    path = EXTERNAL / "handeye_opencv_regression" / "opencv_calibrateHandEye_regression_24871.json"
    data = json.loads(path.read_text())
    B = [make_transform(s["R_gripper2base"], s["t_gripper2base"]) for s in data["stations"]]
    C = [make_transform(s["R_target2cam"], s["t_target2cam"]) for s in data["stations"]]
    truth = np.array(data["T_cam2gripper_true"])
    result = solve_hand_eye(B, C)
    return {
        "max_abs_error": {
            n: float(np.max(np.abs(m.flange_from_camera - truth)))
            for n, m in result.methods.items()
        },
        "chosen": result.chosen,
    }


def _noisy(trials: int, stations: int) -> dict[str, Any]:
    from calibration.boards import solve_board_pose
    from calibration.capture import default_station, sample_hand_eye
    from calibration.handeye import refine_hand_eye, solve_hand_eye
    from calibration.point_set import transform_error

    out: dict[str, Any] = {
        "stations": stations,
        "trials": trials,
        "pose_noise": "0.1 mm, 0.05 deg per axis",
    }
    for pixel_noise in (0.2, 0.5):
        errors: dict[str, list[tuple[float, float]]] = {}
        for trial in range(trials):
            station = default_station(seed=1000 + trial)
            sample = sample_hand_eye(station, stations, pixel_noise, 1e-4, 0.05)
            cams = [solve_board_pose(station.camera, c, station.board)[0] for c in sample.corners]
            first = solve_hand_eye(
                sample.base_from_flange, cams, target_points=station.board.object_points()
            )
            refined = refine_hand_eye(
                first, station.camera, station.board, sample.corners, sample.base_from_flange, cams
            )
            for name, method in refined.methods.items():
                errors.setdefault(name, []).append(
                    transform_error(method.flange_from_camera, sample.flange_from_camera)
                )
            errors.setdefault("best_opencv", []).append(
                transform_error(first.flange_from_camera, sample.flange_from_camera)
            )
        table = {}
        for name, values in errors.items():
            e = np.array(values)
            table[name] = {
                "rotation_deg": {
                    "mean": float(e[:, 0].mean()),
                    "p95": float(np.percentile(e[:, 0], 95)),
                    "max": float(e[:, 0].max()),
                },
                "translation_mm": {
                    "mean": float(1000 * e[:, 1].mean()),
                    "p95": float(1000 * np.percentile(e[:, 1], 95)),
                    "max": float(1000 * e[:, 1].max()),
                },
            }
        out[f"pixel_noise_{pixel_noise}px"] = table
    return out


def _rendered(out_dir: Path, stations: int) -> dict[str, Any]:
    import dataclasses
    import io
    from contextlib import redirect_stdout

    from app.cli import main
    from calibration.camera_io import load_camera, save_camera
    from calibration.capture import SimWristCamera, SimWristRobot, capture_views, default_station
    from calibration.handeye import pose_list
    from calibration.point_set import transform_error

    folder = out_dir / "calibration_capture"
    station = default_station(seed=77, image_noise=2.0)
    robot = SimWristRobot(np.random.default_rng(78))
    targets = [{"tcp_pose": pose_list(T)} for T in station.targets(stations)]
    start = time.perf_counter()
    poses = capture_views(robot, SimWristCamera(station, robot), targets, folder, settle_s=0.0)
    capture_s = time.perf_counter() - start
    save_camera(
        folder / "intrinsics.yaml", dataclasses.replace(station.camera, flange_from_camera=None)
    )
    argv = [
        "calibrate",
        "handeye",
        str(poses),
        "--camera",
        str(folder / "intrinsics.yaml"),
        "--board",
        "9x6",
    ]
    argv += ["--square", str(station.board.square), "--out", str(folder / "wrist.yaml")]
    buffer = io.StringIO()
    start = time.perf_counter()
    with redirect_stdout(buffer):
        code = main(argv)
    solve_s = time.perf_counter() - start
    report = json.loads(buffer.getvalue())
    X = load_camera(folder / "wrist.yaml").flange_from_camera
    assert code == 0 and X is not None
    deg, m = transform_error(X, station.flange_from_camera)
    chain = _chain_error(station, X, robot, 8)
    return {
        "stations": stations,
        "table_point_error_mm": chain,
        "image_noise_grey": 2.0,
        "rotation_error_deg": deg,
        "translation_error_mm": 1000 * m,
        "estimated_corner_noise_px": report["checks"]["pixel_sigma_px"],
        "spread_between_methods": report["spread_between_methods"],
        "capture_s": capture_s,
        "solve_s": solve_s,
    }


def _chain_error(station: Any, flange_from_camera: Any, robot: Any, views: int) -> dict[str, float]:
    """What the calibration is for: board corners seen from new wrist poses, back-projected
    through the reported flange pose and the calibrated X onto the table, against the truth."""
    from calibration.boards import detect_chessboard
    from calibration.camera import back_project_to_plane
    from calibration.handeye import pose_list
    from calibration.se3 import transform_points

    truth = transform_points(station.base_from_board, station.board.object_points())
    errors = []
    for T in station.targets(views):
        robot.move_linear(pose_list(T))
        corners = detect_chessboard(station.render(robot.true_base_from_flange), station.board)
        if corners is None:
            continue
        reported = robot.state().base_from_flange
        points = back_project_to_plane(station.camera, corners, reported @ flange_from_camera, 0.0)
        errors.append(np.linalg.norm(points - truth, axis=1))
    e = 1000 * np.concatenate(errors)
    return {
        "rms": float(np.sqrt(np.mean(e**2))),
        "p95": float(np.percentile(e, 95)),
        "max": float(e.max()),
    }


def _weldment() -> dict[str, Any]:
    from calibration.point_set import load_cloud, register_clouds, transform_error
    from calibration.se3 import make_transform, rotation_about

    folder = EXTERNAL / "icp_weldment_clouds_thillRobot" / "pcd"
    source = load_cloud(str(folder / "rect_block_02_blndr.pcd"))
    target = load_cloud(str(folder / "rect_block_02_dx100_dy50_rz30_blndr.pcd"))
    truth = make_transform(rotation_about([0, 0, 1], np.radians(30.0)), [0.100, 0.050, 0.0])
    result = register_clouds(source, target)
    deg, m = transform_error(result.target_from_source, truth)
    return {
        "initialisation": result.method,
        "fitness": result.fitness,
        "inlier_rmse_mm": 1000 * result.inlier_rmse,
        "rotation_error_deg": deg,
        "translation_error_mm": 1000 * m,
    }


def _timed(fn: Any, *args: Any) -> dict[str, Any]:
    start = time.perf_counter()
    result: dict[str, Any] = fn(*args)
    result["seconds"] = round(time.perf_counter() - start, 2)
    return result


def main(out_dir: Path, trials: int = 20, stations: int = 25) -> dict[str, Any]:
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    result: dict[str, Any] = {}
    if EXTERNAL.is_dir():
        result["opencv_intrinsics"] = _timed(_opencv_intrinsics)
        result["handeye_regression"] = _timed(_regression)
        result["weldment_icp"] = _timed(_weldment)
    else:
        result["external"] = "skipped: ../shared/external is absent"
    result["handeye_noisy_synthetic"] = _timed(_noisy, trials, stations)
    result["handeye_rendered_end_to_end"] = _timed(_rendered, out_dir, 15)
    return result


if __name__ == "__main__":
    out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path("bench/results")
    print(json.dumps(main(out), indent=2))
