"""UR5e kinematics from Universal Robots' DH table: forward kinematics and closed-form IK.

Standard DH (Craig's "distal" convention as UR publishes it): ``T_i = Rz(q_i) Tz(d_i) Tx(a_i)
Rx(alpha_i)``; ``base_from_flange = T_1 ... T_6``. The TCP is the flange times a fixed
``flange_from_tcp`` offset (a UR pose ``[x, y, z, rx, ry, rz]`` in the flange frame, the same
number the teach pendant's TCP setting holds).

The inverse is the usual geometric solution for UR arms (three parallel axes 2-3-4, a spherical-ish
wrist with offsets): shoulder left/right (q1), wrist up/down (q5), elbow up/down (q3) give up to 8
solutions. Derivation used here, in frame 1 (after q1, before q2), where joints 2, 3 and 4 all
turn about z1:

- the wrist-2 origin p05 = p06 - d6 * z6 lies at height d4 along z1: ``p05 . (s1, -c1, 0) = d4``;
- ``R16 = Rz(q2+q3+q4) Ry(-q5) Rz(q6)``, so ``R16[2, 2] = c5`` and
  ``R16[2, :2] = (s5 c6, -s5 s6)``;
- joints 2-3 are a planar 2-link arm reaching the frame-4 origin (x, y in frame 1).

Units: metres and radians. Joints are numbered 1..6 in messages (shoulder pan .. wrist 3).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from calibration.se3 import invert, pose_to_matrix

Array = NDArray[np.float64]

# Universal Robots' published UR5e DH parameters (DESIGN.md).
UR5E_A = (0.0, -0.425, -0.3922, 0.0, 0.0, 0.0)
UR5E_D = (0.1625, 0.0, 0.0, 0.1333, 0.0997, 0.0996)
UR5E_ALPHA = (math.pi / 2, 0.0, 0.0, math.pi / 2, -math.pi / 2, 0.0)

# Controller joint range is +-2 pi on every joint; the planner keeps the elbow within +-pi
# because beyond it the forearm folds through the upper arm.
JOINT_LIMITS_RAD = np.array(
    [2 * math.pi, 2 * math.pi, math.pi, 2 * math.pi, 2 * math.pi, 2 * math.pi]
)
MAX_JOINT_SPEED_RAD_S = math.pi

_TWO_PI = 2.0 * math.pi
# Tolerance for the cosines at the wrist and elbow singularities (a straight arm is at the
# edge of reach, where rounding alone pushes cos q3 past 1 by ~1e-9).
_SINGULAR_EPS = 1e-6
# |sin q5| below this is the singular wrist: acos(1 - 1 ulp) alone is 1.5e-8, and treating
# q5 this small as 0 costs at most ~2e-7 rad of orientation.
_WRIST_EPS = 1e-7


def _dh(a: float, d: float, alpha: float, theta: float) -> Array:
    ct, st = math.cos(theta), math.sin(theta)
    ca, sa = math.cos(alpha), math.sin(alpha)
    return np.array(
        [
            [ct, -st * ca, st * sa, a * ct],
            [st, ct * ca, -ct * sa, a * st],
            [0.0, sa, ca, d],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def _wrap(angle: float) -> float:
    """Angle in (-pi, pi]."""
    return math.atan2(math.sin(angle), math.cos(angle))


@dataclass(frozen=True)
class UR5eKinematics:
    """Forward and inverse kinematics of a UR5e with a fixed TCP offset.

    tcp_offset: ``flange_from_tcp`` as a UR pose (m, axis-angle rad).
    joint_limits: (6,) symmetric limits |q_j| <= joint_limits[j] used when choosing solutions.
    """

    tcp_offset: tuple[float, float, float, float, float, float] = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    joint_limits: tuple[float, ...] = tuple(JOINT_LIMITS_RAD.tolist())
    a: tuple[float, ...] = UR5E_A
    d: tuple[float, ...] = UR5E_D
    alpha: tuple[float, ...] = UR5E_ALPHA
    _flange_from_tcp: Array = field(init=False, repr=False, compare=False)
    _tcp_from_flange: Array = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        flange_from_tcp = pose_to_matrix(np.asarray(self.tcp_offset, dtype=np.float64))
        object.__setattr__(self, "_flange_from_tcp", flange_from_tcp)
        object.__setattr__(self, "_tcp_from_flange", invert(flange_from_tcp))

    # ------------------------------------------------------------------ forward
    def joint_transforms(self, q: ArrayLike) -> list[Array]:
        """``base_from_frame_i`` for i = 1..6 (6 matrices)."""
        qs = np.asarray(q, dtype=np.float64).reshape(6)
        out = []
        T = np.eye(4)
        for i in range(6):
            T = T @ _dh(self.a[i], self.d[i], self.alpha[i], float(qs[i]))
            out.append(T)
        return out

    def fk_flange(self, q: ArrayLike) -> Array:
        """``base_from_flange`` (4x4) for joint angles q (6,)."""
        return self.joint_transforms(q)[-1]

    def fk(self, q: ArrayLike) -> Array:
        """``base_from_tcp`` (4x4)."""
        return self.fk_flange(q) @ self._flange_from_tcp

    def fk_pose(self, q: ArrayLike) -> Array:
        """TCP pose ``[x, y, z, rx, ry, rz]`` for q."""
        T = self.fk(q)
        return np.concatenate([T[:3, 3], matrix_rotvec(T[:3, :3])])

    def fk_pose_many(self, qs: ArrayLike) -> Array:
        """TCP poses (N, 6) for joint angles (N, 6), vectorised over N: the sim robot logs a
        pose per executed sample, thousands per pass."""
        from scipy.spatial.transform import Rotation

        q = np.asarray(qs, dtype=np.float64).reshape(-1, 6)
        n = q.shape[0]
        T = np.broadcast_to(np.eye(4), (n, 4, 4)).copy()
        for i in range(6):
            ct, st = np.cos(q[:, i]), np.sin(q[:, i])
            ca, sa = math.cos(self.alpha[i]), math.sin(self.alpha[i])
            A = np.zeros((n, 4, 4))
            A[:, 0, 0], A[:, 0, 1], A[:, 0, 2], A[:, 0, 3] = ct, -st * ca, st * sa, self.a[i] * ct
            A[:, 1, 0], A[:, 1, 1], A[:, 1, 2], A[:, 1, 3] = st, ct * ca, -ct * sa, self.a[i] * st
            A[:, 2, 1], A[:, 2, 2], A[:, 2, 3] = sa, ca, self.d[i]
            A[:, 3, 3] = 1.0
            T = T @ A
        T = T @ self._flange_from_tcp
        if n == 0:
            return np.zeros((0, 6))
        rotvec = Rotation.from_matrix(T[:, :3, :3]).as_rotvec()
        return np.concatenate([T[:, :3, 3], rotvec], axis=1)

    def flange_from_tcp(self) -> Array:
        return self._flange_from_tcp.copy()

    def tcp_to_flange(self, base_from_tcp: ArrayLike) -> Array:
        """``base_from_flange`` that puts the TCP at ``base_from_tcp``."""
        return np.asarray(base_from_tcp, dtype=np.float64) @ self._tcp_from_flange

    # ------------------------------------------------------------------ inverse
    def ik_flange_all(self, base_from_flange: ArrayLike, q6_hint: float = 0.0) -> Array:
        """All closed-form solutions (k, 6), k <= 8, each angle in (-pi, pi].

        ``q6_hint`` is used for q6 when the wrist is singular (sin q5 ~ 0), where q4 and q6 turn
        about the same axis and only their sum is defined.
        """
        T = np.asarray(base_from_flange, dtype=np.float64)
        # Plain floats: ~10x faster than 4x4 numpy products for this many small steps.
        (r11, r12, r13, px), (r21, r22, r23, py), (r31, r32, r33, pz) = T[:3].tolist()
        a2, a3 = self.a[1], self.a[2]
        d1, d4, d5, d6 = self.d[0], self.d[3], self.d[4], self.d[5]
        # wrist-2 origin p05 = p06 - d6 z6
        wx, wy = px - d6 * r13, py - d6 * r23
        r = math.hypot(wx, wy)
        if r < abs(d4) - 1e-12:
            return np.empty((0, 6))  # wrist centre inside the shoulder cylinder: unreachable
        phi = math.atan2(wy, wx)
        asin_s = math.asin(min(1.0, abs(d4) / r)) if r > 0 else math.pi / 2
        sols: list[list[float]] = []
        for q1 in (phi + asin_s, phi + math.pi - asin_s):
            c1, s1 = math.cos(q1), math.sin(q1)
            # T16 = inv(T01) T with R10 = [[c1, s1, 0], [0, 0, 1], [s1, -c1, 0]], p10 = (0, -d1, 0)
            R16 = (
                (c1 * r11 + s1 * r21, c1 * r12 + s1 * r22, c1 * r13 + s1 * r23),
                (r31, r32, r33),
                (s1 * r11 - c1 * r21, s1 * r12 - c1 * r22, s1 * r13 - c1 * r23),
            )
            p16 = (c1 * px + s1 * py, pz - d1, s1 * px - c1 * py)
            c5 = R16[2][2]
            if abs(c5) > 1.0 + 1e-9:
                continue
            base5 = math.acos(max(-1.0, min(1.0, c5)))
            for q5 in (base5, -base5):
                s5 = math.sin(q5)
                cq5 = math.cos(q5)
                # acos near 1 gives |q5| ~ 1e-8 from rounding alone: treat that as singular
                if abs(s5) < _WRIST_EPS:
                    q6 = q6_hint
                else:
                    q6 = math.atan2(-R16[2][1] / s5, R16[2][0] / s5)
                c6, s6 = math.cos(q6), math.sin(q6)
                # T46 = T45 T56: R46 = [[c5c6, -c5s6, -s5], [s5c6, -s5s6, c5], [-s6, -c6, 0]],
                # p46 = (-d6 s5, d6 c5, d5); T14 = T16 inv(T46)
                R46 = ((cq5 * c6, -cq5 * s6, -s5), (s5 * c6, -s5 * s6, cq5), (-s6, -c6, 0.0))
                p46 = (-d6 * s5, d6 * cq5, d5)
                p64 = [
                    -(R46[0][j] * p46[0] + R46[1][j] * p46[1] + R46[2][j] * p46[2])
                    for j in range(3)
                ]
                x = p16[0] + R16[0][0] * p64[0] + R16[0][1] * p64[1] + R16[0][2] * p64[2]
                y = p16[1] + R16[1][0] * p64[0] + R16[1][1] * p64[1] + R16[1][2] * p64[2]
                # first column of R14 = R16 R46^T: R16 times the first row of R46
                col0 = R46[0]
                r14_00 = R16[0][0] * col0[0] + R16[0][1] * col0[1] + R16[0][2] * col0[2]
                r14_10 = R16[1][0] * col0[0] + R16[1][1] * col0[1] + R16[1][2] * col0[2]
                c3 = (x * x + y * y - a2 * a2 - a3 * a3) / (2.0 * a2 * a3)
                if abs(c3) > 1.0 + _SINGULAR_EPS:
                    continue
                base3 = math.acos(max(-1.0, min(1.0, c3)))
                q234 = math.atan2(r14_10, r14_00)
                for q3 in (base3, -base3):
                    q2 = math.atan2(y, x) - math.atan2(a3 * math.sin(q3), a2 + a3 * math.cos(q3))
                    q4 = q234 - q2 - q3
                    sols.append([_wrap(q1), _wrap(q2), _wrap(q3), _wrap(q4), _wrap(q5), _wrap(q6)])
                    if base3 == 0.0:
                        break  # elbow straight: both branches coincide
                if base5 == 0.0:
                    break
        return np.asarray(sols, dtype=np.float64).reshape(-1, 6)

    def ik_all(self, base_from_tcp: ArrayLike, q6_hint: float = 0.0) -> Array:
        """All solutions (k, 6) that put the TCP at ``base_from_tcp`` (4x4)."""
        return self.ik_flange_all(self.tcp_to_flange(base_from_tcp), q6_hint)

    def ik_pose_all(self, pose: ArrayLike, q6_hint: float = 0.0) -> Array:
        return self.ik_all(pose_matrix(pose), q6_hint)

    def nearest(self, solutions: ArrayLike, q_ref: ArrayLike) -> Array | None:
        """The solution nearest ``q_ref`` (max-abs joint distance), each joint shifted by 2 pi
        where that brings it closer and stays inside the joint limits. None when no solution
        fits the limits."""
        sols = np.asarray(solutions, dtype=np.float64).reshape(-1, 6)
        if len(sols) == 0:
            return None
        ref = np.asarray(q_ref, dtype=np.float64).reshape(6)
        limits = np.asarray(self.joint_limits, dtype=np.float64)
        shifted = ref + (np.mod(sols - ref + math.pi, _TWO_PI) - math.pi)
        # The shift nearest the reference may break a limit the other side of it does not.
        over = np.abs(shifted) > limits + 1e-9
        shifted = np.where(over, shifted - np.copysign(_TWO_PI, shifted), shifted)
        valid = np.all(np.abs(shifted) <= limits + 1e-9, axis=1)
        if not np.any(valid):
            return None
        cost = np.where(valid, np.max(np.abs(shifted - ref), axis=1), np.inf)
        best: Array = shifted[int(np.argmin(cost))].copy()
        return best

    def ik_nearest(self, base_from_tcp: ArrayLike, q_ref: ArrayLike) -> Array | None:
        """The IK solution nearest ``q_ref`` within the joint limits, or None."""
        ref = np.asarray(q_ref, dtype=np.float64).reshape(6)
        return self.nearest(self.ik_all(base_from_tcp, q6_hint=float(ref[5])), ref)

    def ik_pose_nearest(self, pose: ArrayLike, q_ref: ArrayLike) -> Array | None:
        return self.ik_nearest(pose_matrix(pose), q_ref)

    # ------------------------------------------------------------ singularities
    def wrist_center_radius(self, q: ArrayLike) -> float:
        """Distance of the wrist centre (p05) from the shoulder axis minus |d4|: 0 at the
        shoulder singularity, where q1 is undefined."""
        p05 = self.joint_transforms(q)[4][:3, 3]
        return math.hypot(p05[0], p05[1]) - abs(self.d[3])


def wrap_to_pi(q: ArrayLike) -> Array:
    """Angles wrapped to (-pi, pi]."""
    a = np.asarray(q, dtype=np.float64)
    out: Array = np.arctan2(np.sin(a), np.cos(a))
    return out


# Rodrigues' formulas written out: scipy's Rotation costs ~0.1-0.3 ms per call, which dominated
# validating and simulating long paths.
def rotvec_matrix(rv: ArrayLike) -> Array:
    """Axis-angle vector (3,) -> 3x3 rotation."""
    x, y, z = (float(v) for v in np.asarray(rv, dtype=np.float64).reshape(3))
    angle = math.sqrt(x * x + y * y + z * z)
    if angle < 1e-12:
        return np.eye(3)
    x, y, z = x / angle, y / angle, z / angle
    c, s = math.cos(angle), math.sin(angle)
    C = 1.0 - c
    return np.array(
        [
            [c + x * x * C, x * y * C - z * s, x * z * C + y * s],
            [y * x * C + z * s, c + y * y * C, y * z * C - x * s],
            [z * x * C - y * s, z * y * C + x * s, c + z * z * C],
        ]
    )


def matrix_rotvec(R: ArrayLike) -> Array:
    """3x3 rotation -> axis-angle vector with angle in [0, pi]."""
    M = np.asarray(R, dtype=np.float64)
    cos_a = max(-1.0, min(1.0, (M[0, 0] + M[1, 1] + M[2, 2] - 1.0) / 2.0))
    angle = math.acos(cos_a)
    if angle < 1e-9:
        return np.zeros(3)
    if angle > math.pi - 1e-6:
        # near pi the antisymmetric part vanishes: the axis is the dominant column of R + I
        P = M + np.eye(3)
        col = int(np.argmax(np.linalg.norm(P, axis=0)))
        axis = P[:, col] / np.linalg.norm(P[:, col])
        out: Array = axis * angle
        return out
    v = np.array([M[2, 1] - M[1, 2], M[0, 2] - M[2, 0], M[1, 0] - M[0, 1]])
    result: Array = v / (2.0 * math.sin(angle)) * angle
    return result


def pose_matrix(pose: ArrayLike) -> Array:
    """UR pose [x, y, z, rx, ry, rz] -> 4x4 (same as calibration.se3.pose_to_matrix, faster)."""
    p = np.asarray(pose, dtype=np.float64).reshape(6)
    T = np.eye(4)
    T[:3, :3] = rotvec_matrix(p[3:])
    T[:3, 3] = p[:3]
    return T
