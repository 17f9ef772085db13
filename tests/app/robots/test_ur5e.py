"""UR5e kinematics: DH check vectors, closed-form IK round trips, TCP offset, singular wrist."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from app.robots.ur5e import UR5eKinematics
from calibration.se3 import pose_to_matrix

KIN = UR5eKinematics()

CHECK_VECTORS = [
    ([0, 0, 0, 0, 0, 0], (-0.8172, -0.2329, 0.0628)),
    ([0, -math.pi / 2, 0, -math.pi / 2, 0, 0], (0.0, -0.2329, 1.0794)),
    ([0.1, -1.5, 1.5, -1.5, -1.5, 0.2], (-0.4981, -0.19103, 0.48028)),
]


@pytest.mark.parametrize(("q", "expected"), CHECK_VECTORS)
def test_fk_matches_design_check_vectors(q: list[float], expected: tuple[float, ...]) -> None:
    p = KIN.fk_flange(q)[:3, 3]
    assert np.max(np.abs(p - np.asarray(expected))) < 1e-4


def test_fk_flange_is_a_rigid_transform() -> None:
    T = KIN.fk_flange([0.3, -1.2, 1.1, -0.4, 0.9, 2.0])
    assert np.allclose(T[:3, :3].T @ T[:3, :3], np.eye(3), atol=1e-12)
    assert np.isclose(np.linalg.det(T[:3, :3]), 1.0)
    assert np.allclose(T[3], [0, 0, 0, 1])


def _random_q(rng: np.random.Generator) -> np.ndarray:
    q = rng.uniform(-math.pi, math.pi, 6)
    # keep a margin from the singular wrist/elbow, where "the same q back" is ill-posed
    q[4] = math.copysign(rng.uniform(0.15, math.pi - 0.15), rng.uniform(-1, 1))
    q[2] = math.copysign(rng.uniform(0.15, math.pi - 0.15), rng.uniform(-1, 1))
    return q


def _round_trip(n: int, seed: int) -> tuple[int, float, int]:
    rng = np.random.default_rng(seed)
    kin = UR5eKinematics(tcp_offset=(0.0, 0.01, 0.15, 0.0, 0.0, 0.2))
    failures, worst, eight = 0, 0.0, 0
    for _ in range(n):
        q = _random_q(rng)
        T = kin.fk(q)
        sols = kin.ik_all(T, q6_hint=q[5])
        # branches come in elbow pairs; near the reach boundary a shoulder branch drops out
        assert len(sols) in (2, 4, 6, 8)
        eight += len(sols) == 8
        for s in sols:
            worst = max(worst, float(np.max(np.abs(kin.fk(s) - T))))
        near = kin.ik_nearest(T, q)
        if near is None or np.max(np.abs(near - q)) > 1e-6:
            failures += 1
    return failures, worst, eight


def test_ik_round_trip_1000_seeded_poses() -> None:
    failures, worst, eight = _round_trip(1000, seed=7)
    assert failures == 0
    assert worst < 1e-9
    assert eight > 700  # most random reachable poses have all 8 solutions


@pytest.mark.slow
def test_ik_round_trip_10000_seeded_poses() -> None:
    failures, worst, eight = _round_trip(10_000, seed=11)
    assert failures == 0
    assert worst < 1e-9
    assert eight > 7000


angles = st.floats(-math.pi, math.pi, allow_nan=False)


@given(st.lists(angles, min_size=6, max_size=6))
def test_every_ik_solution_reproduces_the_pose(q: list[float]) -> None:
    T = KIN.fk(q)
    sols = KIN.ik_all(T, q6_hint=q[5])
    assert len(sols) >= 1
    # 1 um: exact at generic poses (the seeded runs check 1e-9); at a straight elbow or a
    # singular wrist, rounding in acos near 1 costs a few 1e-8
    for s in sols:
        assert np.max(np.abs(KIN.fk(s)[:3, 3] - T[:3, 3])) < 1e-6
        assert np.max(np.abs(KIN.fk(s)[:3, :3] - T[:3, :3])) < 1e-6


@given(
    st.lists(angles, min_size=6, max_size=6),
    st.lists(st.floats(-0.05, 0.05), min_size=6, max_size=6),
)
def test_nearest_solution_is_nearest_to_the_reference(q: list[float], dq: list[float]) -> None:
    """The solution returned reaches the pose and is no farther from the reference than ``q``
    itself; away from every singularity it is ``q``. Near the shoulder singularity (the wrist
    centre close to the shoulder cylinder) the two q1 branches lie close together and the
    other one can be the nearer (hypothesis found q = [0, 0.328, 2.5, 0, 1, 0]: its second
    branch lies 0.023 rad away, nearer a reference 0.031 rad off in q6 than q is)."""
    q_arr = np.asarray(q)
    if abs(math.sin(q_arr[4])) < 0.1 or abs(math.sin(q_arr[2])) < 0.1:
        return  # singular wrist or elbow: several branches coincide
    ref = q_arr + np.asarray(dq)
    T = KIN.fk(q_arr)
    near = KIN.ik_nearest(T, ref)
    assert near is not None
    assert np.max(np.abs(KIN.fk(near) - T)) < 1e-6
    assert np.max(np.abs(near - ref)) <= np.max(np.abs(q_arr - ref)) + 1e-9
    if KIN.wrist_center_radius(q_arr) > 0.05:  # 5 cm clear of the shoulder singularity
        assert np.max(np.abs(near - q_arr)) < 1e-6


def test_nearest_respects_joint_limits_and_uses_2pi_shifts() -> None:
    q = np.array([0.5, -1.0, 1.2, -1.5, 1.4, -3.0])
    ref = q + np.array([0, 0, 0, 0, 0, 2 * math.pi]) - 0.01  # q6 near -3 + 2 pi = 3.28
    sol = KIN.ik_nearest(KIN.fk(q), ref)
    assert sol is not None
    assert np.isclose(sol[5], -3.0 + 2 * math.pi)  # the 2 pi shift nearest the reference
    elbow_limited = UR5eKinematics(joint_limits=(6.3, 6.3, 1.0, 6.3, 6.3, 6.3))
    assert elbow_limited.ik_nearest(KIN.fk(q), q) is None  # elbow 1.2 rad > 1.0 limit


def test_tcp_offset_moves_the_tcp_along_the_flange_z() -> None:
    kin = UR5eKinematics(tcp_offset=(0, 0, 0.2, 0, 0, 0))
    q = [0.2, -1.3, 1.4, -1.6, -1.5, 0.3]
    flange = kin.fk_flange(q)
    tcp = kin.fk(q)
    assert np.allclose(tcp[:3, 3], flange[:3, 3] + 0.2 * flange[:3, 2])
    assert np.allclose(kin.tcp_to_flange(tcp), flange)


def test_singular_wrist_still_solves_using_the_q6_hint() -> None:
    q = np.array([0.3, -1.2, 1.3, -1.0, 0.0, 0.4])
    T = KIN.fk(q)
    sols = KIN.ik_all(T, q6_hint=0.4)
    assert len(sols) >= 1
    for s in sols:
        assert np.allclose(KIN.fk(s), T, atol=1e-8)


def test_unreachable_pose_has_no_solution() -> None:
    assert len(KIN.ik_pose_all([1.5, 0.0, 0.3, 0, math.pi, 0])) == 0
    assert KIN.ik_nearest(pose_to_matrix([0.0, 0.0, 2.0, 0, 0, 0]), np.zeros(6)) is None


def test_vectorised_fk_matches_the_single_pose_fk() -> None:
    kin = UR5eKinematics(tcp_offset=(0.01, -0.02, 0.15, 0.1, 0.2, 0.3))
    rng = np.random.default_rng(3)
    qs = rng.uniform(-3, 3, (200, 6))
    many = kin.fk_pose_many(qs)
    for q, pose in zip(qs, many, strict=True):
        single = kin.fk_pose(q)
        np.testing.assert_allclose(pose[:3], single[:3], atol=1e-12)
        from calibration.se3 import rotvec_to_matrix

        np.testing.assert_allclose(
            rotvec_to_matrix(pose[3:]), rotvec_to_matrix(single[3:]), atol=1e-9
        )
    assert kin.fk_pose_many(np.zeros((0, 6))).shape == (0, 6)
