"""The shared planner: properties over random valid paths, golden output, degenerate input."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from app.errors import InputError
from app.planning import PlannerConfig, plan, validate_geometry
from app.planning.curve import douglas_peucker, point_to_polyline
from app.planning.planner import cutting_waypoints
from app.planning.validate import blend_problems


def _curve(seed: int, n: int, length: float, bow: float, lift: float, noise: float) -> np.ndarray:
    """A seam-like path: a bowed, slightly wavy line, optionally lifted off the plane."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 1.0, n)
    angle = rng.uniform(-np.pi, np.pi)
    u = np.array([np.cos(angle), np.sin(angle), 0.0])
    v = np.array([-u[1], u[0], 0.0])
    start = np.array([rng.uniform(0.3, 0.6), rng.uniform(-0.3, 0.3), 0.0828])
    lateral = bow * 4 * t * (1 - t) + 0.1 * bow * np.sin(5 * t)
    pts = start + np.outer(t * length, u) + np.outer(lateral * length, v)
    pts[:, 2] += lift * length * np.sin(np.pi * t)
    return pts + rng.normal(0.0, noise, pts.shape)


paths = st.builds(
    _curve,
    seed=st.integers(0, 2**31 - 1),
    n=st.integers(5, 150),
    length=st.floats(0.02, 0.2),
    bow=st.floats(-0.15, 0.15),
    lift=st.sampled_from([0.0, 0.0, 0.1]),
    noise=st.sampled_from([0.0, 2e-5, 1e-4]),
)
configs = st.builds(
    PlannerConfig,
    spacing_m=st.floats(0.002, 0.02),
    dp_tolerance_m=st.floats(5e-5, 5e-4),
    lead_in_m=st.floats(0.0, 0.01),
    lead_out_m=st.floats(0.0, 0.01),
    lead_angle_rad=st.floats(-0.5, 0.5),
    tilt_angle_rad=st.floats(-0.5, 0.5),
    pass_depths_m=st.lists(st.floats(0.0, 0.002), min_size=1, max_size=3).map(tuple),
    max_blend_m=st.floats(0.0, 0.005),
    approach_height_m=st.floats(0.005, 0.05),
)


def _normals(points: np.ndarray, per_point: bool) -> np.ndarray:
    if not per_point:
        return np.array([0.0, 0.0, 1.0])
    # a gently curved surface: normals lean with position
    c = points.mean(axis=0)
    n = np.column_stack([(points[:, :2] - c[:2]) * 0.5, np.ones(len(points))])
    return n


@settings(max_examples=60, deadline=None)
@given(paths, configs, st.booleans())
def test_plan_properties(points: np.ndarray, cfg: PlannerConfig, per_point: bool) -> None:
    normals = _normals(points, per_point)
    tp = plan(points, normals, cfg)
    # finite, orthonormal, legal blends, tool switching at rest: all in validate_geometry
    assert validate_geometry(tp) == []
    assert np.all(np.isfinite(tp.poses))
    R = Rotation.from_rotvec(tp.poses[:, 3:]).as_matrix()
    np.testing.assert_allclose(
        np.einsum("nji,njk->nik", R, R), np.broadcast_to(np.eye(3), R.shape), atol=1e-9
    )
    assert np.all(np.linalg.det(R) > 0.999999)
    assert blend_problems(tp.positions, tp.blend_radii) == []
    # speeds within the configured band; the cut runs once per depth
    cut = tp.tool_on
    assert np.all(tp.speeds[cut] <= cfg.speed_mps + 1e-12)
    assert np.all(tp.speeds[cut] >= cfg.min_speed_mps - 1e-12)
    assert sorted(set(tp.pass_index[cut].tolist())) == list(range(len(cfg.pass_depths_m)))
    assert not tp.tool_on[0] and not tp.tool_on[-1]
    assert tp.blend_radii[0] == 0 and tp.blend_radii[-1] == 0

    pos, nrm, stations, _, curve = cutting_waypoints(points, normals, cfg)
    # monotone progress along the path
    assert np.all(np.diff(stations) > 0)
    # the TCP z axis points into the surface, tipped by exactly the lead and tilt angles
    first = np.flatnonzero(tp.pass_index == 0)
    z = R[first, :, 2]
    expect = np.cos(cfg.lead_angle_rad) * np.cos(cfg.tilt_angle_rad)
    np.testing.assert_allclose(np.einsum("ij,ij->i", z, -nrm[1:]), expect, atol=1e-6)
    # Douglas-Peucker tolerance honoured: the smoothed curve stays within it of the waypoints
    lo = 1 if cfg.lead_in_m > 1e-5 else 0  # the planner leaves out leads under 10 um
    hi = len(pos) - 1 if cfg.lead_out_m > 1e-5 else len(pos)
    d = point_to_polyline(curve.points, pos[lo:hi])
    assert d.max() <= cfg.dp_tolerance_m * (1 + 1e-6) + 1e-12
    # the smoothing follows the input to within a few noise levels (plus the bow's sampling)
    assert np.median(point_to_polyline(points, curve.points)) < 5 * cfg.noise_m + 1e-4


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**31 - 1), st.floats(1e-5, 1e-3), st.booleans())
def test_douglas_peucker_tolerance(seed: int, tol: float, planar: bool) -> None:
    rng = np.random.default_rng(seed)
    pts = np.cumsum(rng.normal(0, 1e-3, (200, 3)), axis=0)
    if planar:
        pts[:, 2] = 0.1
    keep = douglas_peucker(pts, tol)
    assert keep[0] == 0 and keep[-1] == len(pts) - 1 and np.all(np.diff(keep) > 0)
    assert point_to_polyline(pts, pts[keep]).max() <= tol * (1 + 1e-9)


def _golden_input() -> np.ndarray:
    a = np.linspace(0.0, 0.5, 50)
    return np.column_stack([0.4 + 0.2 * np.sin(a), -0.1 + 0.2 * (1 - np.cos(a)), np.full(50, 0.08)])


def test_plan_golden() -> None:
    """Pins the planner's output for a fixed 100 mm arc (radius 0.2 m)."""
    cfg = PlannerConfig(pass_depths_m=(0.0, 0.0005), lead_angle_rad=0.1)
    tp = plan(_golden_input(), [0.0, 0.0, 1.0], cfg)
    assert len(tp) == 58  # per pass: above, start, 26 cut moves (lead-in .. lead-out), retreat
    assert tp.metadata["cut_waypoints_per_pass"] == 27
    assert tp.metadata["length_m"] == pytest.approx(0.1, abs=1e-4)
    np.testing.assert_allclose(
        tp.poses[[0, 1, 2, 29]],
        [
            [0.395999, -0.099988, 0.100000, 3.137595, -0.002208, 0.157011],
            [0.395999, -0.099988, 0.080000, 3.137595, -0.002208, 0.157011],
            [0.399999, -0.099994, 0.080000, 3.138319, 0.023186, 0.157047],
            [0.395999, -0.099988, 0.100000, 3.137595, -0.002208, 0.157011],
        ],
        atol=2e-6,
    )
    np.testing.assert_allclose(tp.blend_radii[2:5], [0.0018, 0.00186747, 0.00186747], atol=1e-8)
    assert tp.tool_on.tolist().count(True) == 2 * 26
    assert tp.pass_index.tolist()[:3] == [-1, -1, 0]


@pytest.mark.parametrize(
    ("points", "message"),
    [
        (np.array([[0.4, 0.0, 0.1]]), "at least 2 distinct points"),
        (np.tile([0.4, 0.0, 0.1], (5, 1)), "at least 2 distinct points"),
        (np.array([[0.4, 0.0, 0.1], [0.4, 0.0, 0.1 + 1e-5]]), "long"),
        (np.array([[0.4, 0.0, 0.1], [np.nan, 0.0, 0.1], [0.5, 0.0, 0.1]]), "finite"),
        (np.zeros((4, 2)), r"\(N, 3\)"),
    ],
)
def test_degenerate_paths_are_input_errors(points: np.ndarray, message: str) -> None:
    with pytest.raises(InputError, match=message):
        plan(points, [0.0, 0.0, 1.0])


def test_self_overlapping_path_is_an_input_error() -> None:
    t = np.linspace(0, 2 * np.pi, 80)
    eight = np.column_stack(
        [0.4 + 0.05 * np.sin(t), 0.05 * np.sin(t) * np.cos(t), np.full(80, 0.08)]
    )
    with pytest.raises(InputError, match="cross"):
        plan(eight, [0.0, 0.0, 1.0])
    back = np.array([[0.40, 0.0, 0.08], [0.45, 0.0, 0.08], [0.42, 0.0, 0.08]])
    with pytest.raises(InputError):
        plan(back, [0.0, 0.0, 1.0])


def test_bad_normals_are_input_errors() -> None:
    pts = _golden_input()
    with pytest.raises(InputError, match="across the travel"):
        plan(pts, [1.0, 0.0, 0.0])
    with pytest.raises(InputError, match="match the points"):
        plan(pts, np.ones((3, 3)))
    flipped = np.tile([0.0, 0.0, 1.0], (50, 1))
    flipped[25:] *= -1
    with pytest.raises(InputError, match="flip"):
        plan(pts, flipped)


def test_config_rejects_nonsense() -> None:
    with pytest.raises(ValueError, match="spacing_m"):
        PlannerConfig(spacing_m=0.0)
    with pytest.raises(ValueError, match="pass_depths_m"):
        PlannerConfig(pass_depths_m=())
    with pytest.raises(ValueError, match="lead_angle_rad"):
        PlannerConfig(lead_angle_rad=45.0)  # degrees by mistake


def test_chord_heading_keeps_one_tool_orientation_along_a_wavy_seam() -> None:
    from app.planning.config import PlannerConfig
    from app.planning.planner import plan
    from calibration.se3 import rotvec_to_matrix

    s = np.linspace(0.0, 0.12, 120)
    pts = np.column_stack([0.4 + s, 0.0005 * np.sin(s * 400), np.full_like(s, 0.08)])
    travel = plan(pts, (0, 0, 1), PlannerConfig(heading="travel"))
    chord = plan(pts, (0, 0, 1), PlannerConfig(heading="chord"))
    x_axes = np.array([rotvec_to_matrix(p[3:])[:, 0] for p in chord.poses])
    np.testing.assert_allclose(x_axes, np.tile(x_axes[0], (len(x_axes), 1)), atol=1e-9)
    assert x_axes[0][0] > np.cos(np.deg2rad(1.0))  # along the seam's overall direction
    spread = np.array([rotvec_to_matrix(p[3:])[:, 0] for p in travel.poses])[:, 1]
    assert np.ptp(spread) > 0.1  # the travel heading follows the waves


def test_hold_heading_keeps_the_given_axis() -> None:
    from app.planning.config import PlannerConfig
    from app.planning.planner import plan
    from calibration.se3 import rotvec_to_matrix

    s = np.linspace(0.0, 0.1, 60)
    pts = np.column_stack([0.4 + s, 0.3 * s, np.full_like(s, 0.08)])
    tp = plan(pts, (0, 0, 1), PlannerConfig(heading="hold", hold_axis=(0.0, 1.0, 0.0)))
    for pose in tp.poses:
        np.testing.assert_allclose(rotvec_to_matrix(pose[3:])[:, 0], [0.0, 1.0, 0.0], atol=1e-9)
    with pytest.raises(ValueError, match="hold_axis"):
        PlannerConfig(heading="hold")
