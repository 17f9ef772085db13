"""seampath calibrate — camera intrinsics, fixed camera to base, hand-eye, depth-camera point sets.

  seampath calibrate intrinsics IMAGE... --board 9x6 --square 0.025 --out CAMERA.yaml \\
      [--flags FIX_ASPECT_RATIO ...]
  seampath calibrate fixed VIEWS.yaml --camera CAMERA.yaml [--board 9x6 --square 0.025] \\
      --out OUT.yaml
  seampath calibrate handeye POSES.json --camera CAMERA.yaml --board 9x6 --square 0.025 \\
      [--out OUT.yaml]
  seampath calibrate pointset PAIRS.yaml --camera CAMERA.yaml --out OUT.yaml [--mount fixed|wrist]

Each prints one JSON object on stdout and writes the camera file atomically; on bad input
(board in too few images, degenerate motion, malformed pose file, ...) it exits 2 with one
line on stderr and writes nothing.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

FIXED_HELP = """\
VIEWS.yaml (YAML or JSON; image paths relative to it; metres, radians) holds either
  board_views: [{image: fixed_000.png, base_from_board: [x, y, z, rx, ry, rz] or 4x4}, ...]
or
  point_pairs: [{base: [x, y, z], camera: [x, y, z]} | {base: [x, y, z], pixel: [u, v]}, ...]
(camera: 3D points of a depth camera, rigid fit; pixel: a 2D camera, PnP, >= 4 points)."""

HANDEYE_HELP = """\
POSES.json (written by calibration.capture; image paths relative to it; metres, radians):
  {"frame": "base_from_flange",
   "views": [{"image": "view_000.png", "base_from_flange": [x, y, z, rx, ry, rz]}, ...]}
or {"images": [...], "base_from_flange": [...]} with lists of equal length."""

POINTSET_HELP = """\
PAIRS.yaml (YAML or JSON; paths relative to it; metres, radians):
  point_pairs: [{base: [x, y, z], camera: [x, y, z]}, ...]   # touched with the TCP / in the cloud
  camera_cloud: scan.pcd       # optional: the part as the camera sees it (camera frame)
  base_cloud: part_base.pcd    # optional: the same part in the base frame (model or scan)
  base_from_flange: [x, y, z, rx, ry, rz]   # --mount wrist: the flange pose at capture
Pairs give the SVD (Umeyama) fit; with both clouds, ICP refines it. Clouds without pairs:
FPFH + RANSAC and principal-axes starts, then ICP (a symmetric part may need pairs)."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    sub = parser.add_subparsers(dest="calib", required=True, parser_class=type(parser))

    p = sub.add_parser(
        "intrinsics", help="chessboard or ChArUco images -> camera file (calibrateCamera)"
    )
    p.add_argument("images", nargs="+", type=Path, metavar="IMAGE")
    kind = p.add_mutually_exclusive_group(required=True)
    kind.add_argument("--board", help="chessboard inner corners COLSxROWS, e.g. 9x6")
    kind.add_argument("--charuco", help="ChArUco board squares SQUARESxSQUARES, e.g. 7x5")
    p.add_argument("--square", type=float, required=True, help="square size in metres")
    p.add_argument("--marker", type=float, default=None, help="ChArUco marker size in metres")
    p.add_argument("--dictionary", default="DICT_4X4_50", help="ChArUco ArUco dictionary")
    p.add_argument("--out", type=Path, required=True, help="camera file to write (YAML)")
    p.add_argument(
        "--flags",
        nargs="+",
        default=[],
        metavar="FLAG",
        help="OpenCV CALIB_* flags without the prefix: FIX_ASPECT_RATIO, FIX_PRINCIPAL_POINT, "
        "ZERO_TANGENT_DIST, FIX_FOCAL_LENGTH, FIX_K1, FIX_K2, FIX_K3 (OpenCV's stored result for "
        "its sample set used FIX_ASPECT_RATIO)",
    )
    p.add_argument("--aspect-ratio", type=float, default=1.0, help="fx/fy kept by FIX_ASPECT_RATIO")
    p.add_argument(
        "--name", default=None, help="camera_name in the file (default: the file's stem)"
    )

    p = sub.add_parser(
        "fixed",
        help="base_from_camera from board views at known poses or touched points",
        description=FIXED_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("views", type=Path, metavar="VIEWS.yaml")
    p.add_argument("--camera", type=Path, required=True, help="camera file with the intrinsics")
    _board_args(p, required=False)
    p.add_argument("--out", type=Path, required=True)

    p = sub.add_parser(
        "handeye",
        help="wrist camera: flange_from_camera from flange poses and board images",
        description=HANDEYE_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("poses", type=Path, metavar="POSES.json")
    p.add_argument("--camera", type=Path, required=True, help="camera file with the intrinsics")
    _board_args(p, required=True)
    p.add_argument(
        "--out", type=Path, default=None, help="camera file to write (default: --camera)"
    )
    p.add_argument(
        "--method",
        default="refined",
        choices=["refined", "best", "tsai", "park", "horaud", "andreff", "daniilidis"],
        help="result to write: 'refined' (default: joint reprojection refinement from the most "
        "consistent OpenCV method), 'best' (that OpenCV method) or one named method",
    )
    p.add_argument("--pose-sigma-mm", type=float, default=0.1, help="robot pose noise per axis")
    p.add_argument(
        "--pose-sigma-deg", type=float, default=0.05, help="robot rotation noise per axis"
    )

    p = sub.add_parser(
        "pointset",
        help="depth camera: SVD on touched point pairs, refined by ICP of the part's clouds",
        description=POINTSET_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("pairs", type=Path, metavar="PAIRS.yaml")
    p.add_argument("--camera", type=Path, required=True, help="camera file with the intrinsics")
    p.add_argument("--out", type=Path, required=True)
    p.add_argument(
        "--mount",
        choices=["fixed", "wrist"],
        default="fixed",
        help="fixed: write base_from_camera; wrist: flange_from_camera (needs base_from_flange)",
    )


def _board_args(p: argparse.ArgumentParser, required: bool) -> None:
    p.add_argument("--board", required=required, help="inner corners COLSxROWS, e.g. 9x6")
    p.add_argument("--square", type=float, required=required, help="square size in metres")


def _board(args: argparse.Namespace) -> Any:
    from app.errors import InputError
    from calibration.boards import parse_board

    if args.board is None or args.square is None:
        raise InputError("--board/--square: expected both for board views")
    return parse_board(args.board, args.square)


def run(args: argparse.Namespace) -> int:
    handler = {
        "intrinsics": _intrinsics,
        "fixed": _fixed,
        "handeye": _handeye,
        "pointset": _pointset,
    }[args.calib]
    result = handler(args)
    from app.io_utils import to_json

    print(to_json(result))
    return 0


def _intrinsics(args: argparse.Namespace) -> dict[str, Any]:
    from app.io_utils import read_image, write_image
    from calibration.camera_io import save_camera
    from calibration.intrinsics import (
        calibrate_intrinsics,
        coverage_fraction,
        coverage_image,
        parse_flags,
    )

    if args.charuco is not None:
        from app.errors import InputError
        from calibration.boards import parse_charuco

        if args.marker is None:
            raise InputError("--marker: expected the ChArUco marker size in metres with --charuco")
        board: Any = parse_charuco(args.charuco, args.square, args.marker, args.dictionary)
    else:
        board = _board(args)
    flags = parse_flags(args.flags)
    images = [(str(path), read_image(path, grayscale=True)) for path in args.images]
    result = calibrate_intrinsics(
        images, board, flags, args.aspect_ratio, camera_name=args.name or args.out.stem
    )
    coverage_path = args.out.with_name(args.out.stem + ".coverage.png")
    save_camera(args.out, result.camera)
    write_image(coverage_path, coverage_image(result))
    summary = result.summary()
    summary["coverage_fraction"] = coverage_fraction(result)
    summary["camera_file"] = str(args.out)
    summary["coverage_png"] = str(coverage_path)
    return summary


def _fixed(args: argparse.Namespace) -> dict[str, Any]:
    from dataclasses import replace

    from app.errors import InputError
    from app.io_utils import read_image
    from calibration.boards import detect_chessboard
    from calibration.camera_io import load_camera, save_camera
    from calibration.extrinsics import (
        fixed_from_board_views,
        fixed_from_pixels,
        fixed_from_points,
        load_fixed_file,
    )

    camera = load_camera(args.camera)
    data = load_fixed_file(args.views)
    rejected: list[str] = []
    if "board_views" in data:
        board = _board(args)
        board.require_oriented()
        views = []
        for image_path, base_from_board in data["board_views"]:
            image = read_image(image_path, grayscale=True)
            if image.shape[:2] != (camera.height, camera.width):
                raise InputError(
                    f"{image_path}: expected {camera.width}x{camera.height} (the camera file's "
                    f"size), got {image.shape[1]}x{image.shape[0]}"
                )
            corners = detect_chessboard(image, board)
            if corners is None:
                rejected.append(str(image_path))
            else:
                views.append((str(image_path), corners, base_from_board))
        if not views:
            raise InputError(
                f"{args.views}: board_views: the board was found in none of the images"
            )
        result = fixed_from_board_views(camera, board, views)
    else:
        base, cam, pix = data["point_pairs"]
        where = f"{args.views}: point_pairs"
        result = (
            fixed_from_points(base, cam, where)
            if cam is not None
            else fixed_from_pixels(camera, base, pix, where)
        )
    save_camera(
        args.out, replace(camera, base_from_camera=result.base_from_camera, flange_from_camera=None)
    )
    summary = result.summary()
    summary["rejected"] = rejected
    summary["camera_file"] = str(args.out)
    return summary


def _handeye(args: argparse.Namespace) -> dict[str, Any]:
    from dataclasses import replace

    from app.errors import InputError
    from app.io_utils import read_image
    from calibration.boards import detect_chessboard, solve_board_pose
    from calibration.camera_io import load_camera, save_camera
    from calibration.handeye import (
        MIN_STATIONS,
        load_pose_file,
        refine_hand_eye,
        solve_hand_eye,
    )

    camera = load_camera(args.camera)
    board = _board(args)
    board.require_oriented()
    entries = load_pose_file(args.poses)
    rejected: list[str] = []
    flanges, cams, corners_all = [], [], []
    per_view: dict[str, float] = {}
    for entry in entries:
        image = read_image(entry.image, grayscale=True)
        if image.shape[:2] != (camera.height, camera.width):
            raise InputError(
                f"{entry.image}: expected {camera.width}x{camera.height} (the camera file's size), "
                f"got {image.shape[1]}x{image.shape[0]}"
            )
        corners = detect_chessboard(image, board)
        if corners is None:
            rejected.append(str(entry.image))
            continue
        camera_from_target, view_rms = solve_board_pose(camera, corners, board)
        per_view[str(entry.image)] = view_rms
        flanges.append(entry.base_from_flange)
        cams.append(camera_from_target)
        corners_all.append(corners)
    if len(flanges) < MIN_STATIONS:
        raise InputError(
            f"{args.poses}: expected at least {MIN_STATIONS} views with the board found, got "
            f"{len(flanges)} (not found in {len(rejected)})"
        )
    methods = ("tsai", "park", "horaud", "andreff", "daniilidis")
    result = solve_hand_eye(
        flanges, cams, methods, target_points=board.object_points(), where=str(args.poses)
    )
    if args.method == "refined":
        result = refine_hand_eye(
            result,
            camera,
            board,
            corners_all,
            flanges,
            cams,
            pose_sigma_m=args.pose_sigma_mm / 1000.0,
            pose_sigma_deg=args.pose_sigma_deg,
        )
        X = result.flange_from_camera
    elif args.method == "best":
        X = result.flange_from_camera
    else:
        if args.method not in result.methods:
            raise InputError(f"--method: {args.method} found no solution on these data")
        X = result.methods[args.method].flange_from_camera
    out = args.out or args.camera
    save_camera(out, replace(camera, flange_from_camera=X, base_from_camera=None))
    summary = result.summary()
    summary["written"] = args.method if args.method not in ("refined", "best") else result.chosen
    summary["flange_from_camera"] = X.tolist()
    summary["per_view_pnp_rms_px"] = per_view
    summary["rejected"] = rejected
    summary["camera_file"] = str(out)
    return summary


def _pointset(args: argparse.Namespace) -> dict[str, Any]:
    from dataclasses import replace

    from app.errors import InputError
    from calibration.camera_io import load_camera, save_camera
    from calibration.handeye import pose_list
    from calibration.point_set import calibrate_point_set, load_pointset_file
    from calibration.se3 import invert

    camera = load_camera(args.camera)
    data = load_pointset_file(str(args.pairs))
    if args.mount == "wrist" and data.base_from_flange is None:
        raise InputError(
            f"{args.pairs}: base_from_flange: expected the flange pose for --mount wrist"
        )
    base_from_camera, report = calibrate_point_set(data, where=f"{args.pairs}: point_pairs")
    if args.mount == "wrist":
        assert data.base_from_flange is not None
        X = invert(data.base_from_flange) @ base_from_camera
        model = replace(camera, flange_from_camera=X, base_from_camera=None)
        report["flange_from_camera"] = X.tolist()
        report["flange_from_camera_pose"] = pose_list(X)
    else:
        model = replace(camera, base_from_camera=base_from_camera, flange_from_camera=None)
    save_camera(args.out, model)
    report["base_from_camera"] = base_from_camera.tolist()
    report["camera_file"] = str(args.out)
    return report
