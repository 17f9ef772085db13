"""Hand-eye: OpenCV's exact regression case, noisy synthetic stations, degenerate input."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import example, given
from hypothesis import strategies as st

from app.errors import InputError
from calibration.boards import solve_board_pose
from calibration.capture import default_station, sample_hand_eye
from calibration.handeye import (
    METHODS,
    check_motions,
    load_pose_file,
    parse_pose,
    pose_list,
    refine_hand_eye,
    solve_hand_eye,
)
from calibration.point_set import transform_error
from calibration.se3 import invert, make_transform, pose_to_matrix, rotvec_to_matrix


def _regression(external: Path) -> tuple[list[np.ndarray], list[np.ndarray], np.ndarray]:
    path = external / "handeye_opencv_regression" / "opencv_calibrateHandEye_regression_24871.json"
    data = json.loads(path.read_text())
    B = [make_transform(s["R_gripper2base"], s["t_gripper2base"]) for s in data["stations"]]
    C = [make_transform(s["R_target2cam"], s["t_target2cam"]) for s in data["stations"]]
    return B, C, np.array(data["T_cam2gripper_true"], dtype=np.float64)


def test_opencv_regression_exact_for_every_method(external: Path) -> None:
    B, C, truth = _regression(external)
    result = solve_hand_eye(B, C)
    assert set(result.methods) == set(METHODS)
    for method in result.methods.values():
        assert np.max(np.abs(method.flange_from_camera - truth)) < 1e-9, method.method
    assert np.max(np.abs(result.flange_from_camera - truth)) < 1e-9
    assert result.spread_deg < 1e-9 and result.spread_m < 1e-9


def _noisy(seed: int, n: int, pixel_noise: float) -> tuple[float, float, float, float]:
    station = default_station(seed=seed)
    sample = sample_hand_eye(station, n, pixel_noise, pose_noise_m=1e-4, pose_noise_deg=0.05)
    cams = [solve_board_pose(station.camera, c, station.board)[0] for c in sample.corners]
    first = solve_hand_eye(
        sample.base_from_flange, cams, target_points=station.board.object_points()
    )
    refined = refine_hand_eye(
        first, station.camera, station.board, sample.corners, sample.base_from_flange, cams
    )
    deg, m = transform_error(refined.flange_from_camera, sample.flange_from_camera)
    deg0, m0 = transform_error(first.flange_from_camera, sample.flange_from_camera)
    return deg, m, deg0, m0


def test_noisy_station_meets_the_accuracy_budget() -> None:
    # 25 stations, 0.5 px corner noise, 0.1 mm / 0.05 deg pose noise per axis.
    errors = np.array([_noisy(seed, 25, 0.5) for seed in (1, 2, 3)])
    assert errors[:, 0].mean() <= 0.1 and errors[:, 1].mean() <= 0.5e-3
    assert errors[:, 0].max() <= 0.2 and errors[:, 1].max() <= 1e-3
    # The refinement does at least as well as the best OpenCV method on average.
    assert errors[:, 0].mean() <= errors[:, 2].mean() * 1.05


def test_noise_free_station_is_exact() -> None:
    station = default_station(seed=5)
    sample = sample_hand_eye(station, 6, 0.0, 0.0, 0.0)
    cams = [solve_board_pose(station.camera, c, station.board)[0] for c in sample.corners]
    result = solve_hand_eye(sample.base_from_flange, cams)
    deg, m = transform_error(result.flange_from_camera, station.flange_from_camera)
    assert deg < 1e-5 and m < 1e-7


def _stations(rotvecs: list[list[float]]) -> tuple[list[np.ndarray], list[np.ndarray]]:
    X = make_transform(rotvec_to_matrix([0.1, -0.2, 1.5]), [0.03, -0.05, 0.04])
    Z = make_transform(rotvec_to_matrix([np.pi, 0, 0.2]), [0.5, -0.1, 0.0])
    B = [
        make_transform(rotvec_to_matrix(rv), [0.4 + 0.02 * i, -0.1 * i, 0.3 + 0.01 * i])
        for i, rv in enumerate(rotvecs)
    ]
    C = [invert(Bi @ X) @ Z for Bi in B]
    return B, C


def test_pure_translation_is_refused() -> None:
    B, C = _stations([[np.pi, 0, 0]] * 5)
    with pytest.raises(InputError, match="pure translation"):
        solve_hand_eye(B, C)


def test_rotations_about_one_axis_are_refused() -> None:
    B, C = _stations([[np.pi + a, 0, 0] for a in (0.0, 0.2, -0.3, 0.4)])
    with pytest.raises(InputError, match="about one axis"):
        solve_hand_eye(B, C)


def test_mismatched_counts_are_refused() -> None:
    B, C = _stations([[3.0, 0.1, 0], [2.8, 0.3, 0.2], [3.1, -0.3, 0.1], [2.9, 0, -0.4]])
    with pytest.raises(InputError, match="as many board views as robot poses"):
        solve_hand_eye(B, C[:3])


def test_too_few_stations_are_refused() -> None:
    B, C = _stations([[3.0, 0.1, 0], [2.8, 0.3, 0.2]])
    with pytest.raises(InputError, match="at least 3 stations"):
        solve_hand_eye(B, C)


def test_shuffled_poses_are_caught() -> None:
    B, C = _stations([[3.0, 0.1, 0], [2.6, 0.5, 0.2], [3.1, -0.4, 0.1], [2.9, 0, -0.5]])
    with pytest.raises(InputError, match="disagree"):
        solve_hand_eye(B, [C[1], C[0], C[3], C[2]])


@given(
    st.lists(
        st.tuples(*[st.floats(-0.6, 0.6)] * 3),
        min_size=4,
        max_size=8,
    ).filter(lambda v: np.linalg.matrix_rank(np.array(v) - np.array(v)[0], tol=0.1) >= 2)
)
# found by hypothesis: a station that only translates from the one before it leaves OpenCV's
# Park 0.0017 deg off on noise-free poses (Tsai refuses these motions)
@example(
    rotvecs=[(0.0625, 0.0, -0.25), (0.0, 0.0625, -0.25), (0.0, 0.0625, -0.25), (0.0, -0.375, 0.0)]
)
def test_varied_rotations_solve_exactly(rotvecs: list[tuple[float, float, float]]) -> None:
    B, C = _stations([[np.pi + a, b, c] for a, b, c in rotvecs])
    try:
        check_motions(B, C)
    except InputError:
        return  # a draw that is still too degenerate is refused, which is the right answer
    result = solve_hand_eye(B, C, methods=("tsai", "park"))
    X = make_transform(rotvec_to_matrix([0.1, -0.2, 1.5]), [0.03, -0.05, 0.04])
    deg, m = transform_error(result.flange_from_camera, X)
    # noise-free, but relative rotations of only ~0.1 rad (and a step that only translates,
    # above) condition the solve to ~2e-3 deg, 25x under the robot pose noise the noisy test draws
    assert deg < 5e-3 and m < 1e-5


def test_pose_parsing() -> None:
    pose = [0.4, -0.1, 0.3, 3.0, 0.1, -0.2]
    T = parse_pose(pose, "p")
    assert np.allclose(pose_list(T), pose)
    assert np.allclose(parse_pose(T.tolist(), "p"), T)
    with pytest.raises(InputError, match=r"views\[0\]"):
        parse_pose([1, 2, 3], "views[0]")
    with pytest.raises(InputError, match="rigid"):
        parse_pose(np.diag([2.0, 1, 1, 1]).tolist(), "m")
    with pytest.raises(InputError, match="finite"):
        parse_pose([0, 0, float("nan"), 0, 0, 0], "p")


def test_pose_file_forms_and_errors(tmp_path: Path) -> None:
    good = {"frame": "base_from_flange", "views": [{"image": "a.png", "base_from_flange": [0] * 6}]}
    (tmp_path / "p.json").write_text(json.dumps(good))
    entries = load_pose_file(tmp_path / "p.json")
    assert entries[0].image == tmp_path / "a.png"
    assert np.allclose(entries[0].base_from_flange, pose_to_matrix([0] * 6))

    cases = {
        "not json": "{",
        "missing views": json.dumps({"frame": "base_from_flange"}),
        "bad frame": json.dumps({"frame": "flange_from_base", "views": []}),
        "bad entry": json.dumps({"views": [{"image": "a.png"}]}),
        "bad pose": json.dumps({"views": [{"image": "a.png", "base_from_flange": [1, 2]}]}),
        "count": json.dumps({"images": ["a.png", "b.png"], "base_from_flange": [[0] * 6]}),
    }
    expected = {
        "not json": "expected JSON",
        "missing views": "expected key 'views'",
        "bad frame": "frame: expected 'base_from_flange'",
        "bad entry": r"views\[0\]: expected \{image, base_from_flange\}",
        "bad pose": r"views\[0\]\.base_from_flange",
        "count": "1 poses for 2 images",
    }
    for name, text in cases.items():
        path = tmp_path / f"{name.replace(' ', '_')}.json"
        path.write_text(text)
        with pytest.raises(InputError, match=expected[name]) as info:
            load_pose_file(path)
        assert str(path) in str(info.value)
        assert "\n" not in str(info.value)


@pytest.mark.slow
@pytest.mark.parametrize("pixel_noise", [0.2, 0.5])
def test_noisy_budget_over_twenty_trials(pixel_noise: float) -> None:
    """The benchmark's figure as a test: mean error over 20 stations sets of 25 poses."""
    errors = np.array([_noisy(1000 + seed, 25, pixel_noise) for seed in range(20)])
    assert errors[:, 0].mean() <= 0.1
    assert errors[:, 1].mean() <= 0.5e-3
