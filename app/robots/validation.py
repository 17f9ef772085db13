"""Checks every command against the robot's limits before the first byte goes to a controller.

Both backends (sim and ur_rtde) call the same functions here, so a path that the simulator
accepts is exactly a path the real robot is allowed to receive. A path that fails sends nothing.

``validate_toolpath`` checks, in this order, for each waypoint i (0-based, as in the Toolpath):

- finite values; speed > 0, acceleration > 0, blend radius >= 0;
- TCP speed and acceleration within the limits;
- the TCP inside the workspace box;
- an IK solution within the joint limits, chosen nearest the previous configuration (the first
  from ``q_start``), followed along the straight TCP line in steps of at most
  ``segment_check_step_m`` / 0.1 rad, because the controller moves the TCP linearly and a
  segment between two good waypoints can still cross a singularity;
- no joint jump above ``max_joint_jump_rad`` between consecutive checked configurations;
- joint speeds (the joint change over the move's duration at the commanded TCP speed);
- wrist (|sin q5|), elbow (|sin q3|) and shoulder (wrist centre vs the d4 cylinder) margins;
- legal blends: r_i <= half the shorter adjacent segment, r_i + r_{i+1} <= the segment between
  them, r = 0 at the last waypoint (UR stops there).

Every rejection names the waypoint and the limit, e.g.
``waypoint 17: joint 3 jump 0.82 rad > 0.5 rad``. Joints are numbered 1..6.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from app.errors import SafetyError
from app.planning.toolpath import Toolpath
from app.robots.config import RobotLimits
from app.robots.ur5e import UR5eKinematics, matrix_rotvec, rotvec_matrix

Array = NDArray[np.float64]

# Orientation step for following a segment (rad): small enough that a joint jump bigger than
# the bound between two steps can only mean a branch flip or a singularity.
ROTATION_CHECK_STEP_RAD = 0.1
_EPS_LEN = 1e-9


@dataclass(frozen=True)
class Rejection:
    """One broken limit. ``waypoint`` is the Toolpath index (-1: the start configuration or the
    path as a whole); ``limit`` a short key such as ``joint_jump``; ``message`` one line."""

    waypoint: int
    limit: str
    message: str

    def __str__(self) -> str:
        return self.message


@dataclass
class ValidationReport:
    """What validation found. ``joint_solutions`` (N, 6) holds the chosen configuration at each
    waypoint (NaN where none); the cycle stores the report in its run record."""

    ok: bool
    errors: list[Rejection]
    joint_solutions: Array
    segment_lengths_m: Array
    segment_durations_s: Array
    min_abs_sin_q5: float
    truncated: bool = False
    warnings: list[str] = field(default_factory=list)

    @property
    def estimated_duration_s(self) -> float:
        return float(np.nansum(self.segment_durations_s))

    def summary(self) -> str:
        if self.ok:
            return f"ok: {len(self.joint_solutions)} waypoints, ~{self.estimated_duration_s:.2f} s"
        more = f" (and {len(self.errors) - 1} more)" if len(self.errors) > 1 else ""
        return f"{self.errors[0].message}{more}"

    def raise_if_failed(self) -> None:
        """SafetyError with the first rejection (and how many more) when the path failed."""
        if not self.ok:
            raise SafetyError(f"path rejected, nothing sent: {self.summary()}")

    def to_dict(self) -> dict[str, Any]:
        return {
            "ok": self.ok,
            "errors": [
                {"waypoint": e.waypoint, "limit": e.limit, "message": e.message}
                for e in self.errors
            ],
            "truncated": self.truncated,
            "waypoints": int(len(self.joint_solutions)),
            "estimated_duration_s": round(self.estimated_duration_s, 4),
            "min_abs_sin_q5": round(self.min_abs_sin_q5, 5),
            "joint_solutions": [
                [float(x) if math.isfinite(x) else None for x in row]
                for row in self.joint_solutions
            ],
        }


class _Collector:
    def __init__(self, max_errors: int) -> None:
        self.errors: list[Rejection] = []
        self.max_errors = max_errors
        self.truncated = False

    def add(self, waypoint: int, limit: str, detail: str) -> None:
        if len(self.errors) >= self.max_errors:
            self.truncated = True
            return
        where = f"waypoint {waypoint}" if waypoint >= 0 else "start"
        self.errors.append(Rejection(waypoint, limit, f"{where}: {detail}"))

    @property
    def full(self) -> bool:
        return len(self.errors) >= self.max_errors


def _fmt(x: float) -> str:
    return f"{x:.4g}"


def check_configuration(
    q: Array,
    kin: UR5eKinematics,
    limits: RobotLimits,
    waypoint: int,
    out: _Collector,
    what: str = "",
) -> bool:
    """Singularity margins of one configuration; False when one is broken."""
    ok = True
    s5 = abs(math.sin(q[4]))
    if s5 < limits.wrist_singularity_margin:
        out.add(
            waypoint,
            "wrist_singularity",
            f"wrist singularity{what} |sin q5| {_fmt(s5)} < {_fmt(limits.wrist_singularity_margin)}",
        )
        ok = False
    s3 = abs(math.sin(q[2]))
    if s3 < limits.elbow_singularity_margin:
        out.add(
            waypoint,
            "elbow_singularity",
            f"elbow singularity{what} |sin q3| {_fmt(s3)} < {_fmt(limits.elbow_singularity_margin)}",
        )
        ok = False
    radius = kin.wrist_center_radius(q)
    if radius < limits.shoulder_singularity_margin_m:
        out.add(
            waypoint,
            "shoulder_singularity",
            f"shoulder singularity{what} wrist centre {_fmt(radius)} m from the singular cylinder < {_fmt(limits.shoulder_singularity_margin_m)} m",
        )
        ok = False
    return ok


def _in_box(p: Array, limits: RobotLimits) -> int:
    """-1 when inside the box, else the first axis outside."""
    lo, hi = limits.workspace.min_m, limits.workspace.max_m
    for axis in range(3):
        if not (lo[axis] <= p[axis] <= hi[axis]):
            return axis
    return -1


def _box_error(
    p: Array, axis: int, limits: RobotLimits, waypoint: int, out: _Collector, what: str = ""
) -> None:
    name = "xyz"[axis]
    lo, hi = limits.workspace.min_m[axis], limits.workspace.max_m[axis]
    out.add(
        waypoint,
        "workspace",
        f"TCP{what} {name} = {_fmt(p[axis])} m outside the workspace box [{_fmt(lo)}, {_fmt(hi)}] m",
    )


def check_start(q_start: ArrayLike, kin: UR5eKinematics, out: _Collector) -> Array | None:
    q = np.asarray(q_start, dtype=np.float64).reshape(-1)
    if q.shape != (6,) or not np.all(np.isfinite(q)):
        out.add(
            -1, "finite", f"start configuration must be 6 finite joint angles, got {q.tolist()}"
        )
        return None
    lim = np.asarray(kin.joint_limits)
    for j in range(6):
        if abs(q[j]) > lim[j] + 1e-9:
            out.add(
                -1, "joint_limit", f"joint {j + 1} at {_fmt(q[j])} rad outside +-{_fmt(lim[j])} rad"
            )
            return None
    return q


def _follow_segment(
    kin: UR5eKinematics,
    limits: RobotLimits,
    T_from: Array,
    T_to: Array,
    q_from: Array,
    waypoint: int,
    out: _Collector,
) -> tuple[Array | None, float, list[Array]]:
    """IK along the straight TCP line from T_from to T_to (both base_from_tcp), starting at
    q_from. Returns (q at T_to or None, largest per-step joint change, the chain)."""
    length = float(np.linalg.norm(T_to[:3, 3] - T_from[:3, 3]))
    rotvec = matrix_rotvec(T_from[:3, :3].T @ T_to[:3, :3])
    angle = float(np.linalg.norm(rotvec))
    n = max(
        1,
        math.ceil(length / limits.segment_check_step_m - 1e-9),
        math.ceil(angle / ROTATION_CHECK_STEP_RAD - 1e-9),
    )
    R0 = T_from[:3, :3]
    q = q_from
    chain = [q_from]
    for k in range(1, n + 1):
        f = k / n
        if k == n:
            T = T_to
        else:
            T = np.eye(4)
            T[:3, :3] = R0 @ rotvec_matrix(rotvec * f)
            T[:3, 3] = T_from[:3, 3] + f * (T_to[:3, 3] - T_from[:3, 3])
            axis = _in_box(T[:3, 3], limits)
            if axis >= 0:
                _box_error(T[:3, 3], axis, limits, waypoint, out, " on the way")
                return None, 0.0, chain
        sols = kin.ik_all(T, q6_hint=float(q[5]))
        if len(sols) == 0:
            where = "" if k == n else f" on the way ({f:.0%} of the segment)"
            out.add(waypoint, "ik", f"unreachable{where}: no IK solution")
            return None, 0.0, chain
        nxt = kin.nearest(sols, q)
        if nxt is None:
            where = "" if k == n else f" on the way ({f:.0%} of the segment)"
            out.add(waypoint, "joint_limit", f"no IK solution{where} within the joint limits")
            return None, 0.0, chain
        q = nxt
        chain.append(q)
    steps = np.abs(np.diff(np.asarray(chain), axis=0))
    return q, float(steps.max()) if steps.size else 0.0, chain


def validate_toolpath(
    toolpath: Toolpath,
    kinematics: UR5eKinematics,
    limits: RobotLimits,
    q_start: ArrayLike,
    *,
    max_errors: int = 20,
) -> ValidationReport:
    """Check a whole path before any of it is sent; see the module docstring for the checks.

    The move into waypoint 0 starts at the TCP pose of ``q_start``. Collecting stops after
    ``max_errors`` rejections (``truncated`` is then set)."""
    out = _Collector(max_errors)
    n = len(toolpath)
    q_sol = np.full((n, 6), np.nan)
    seg_len = np.full(n, np.nan)
    seg_dur = np.full(n, np.nan)
    min_s5 = math.inf
    if n == 0:
        out.add(-1, "path", "path has no waypoints")
        return ValidationReport(False, out.errors, q_sol, seg_len, seg_dur, math.nan)
    q_prev = check_start(q_start, kinematics, out)
    if q_prev is None:
        return ValidationReport(False, out.errors, q_sol, seg_len, seg_dur, math.nan)
    T_prev = kinematics.fk(q_prev)
    poses, v, acc, r = toolpath.poses, toolpath.speeds, toolpath.accelerations, toolpath.blend_radii

    for i in range(n):
        if out.full:
            out.truncated = True
            break
        bad = False
        if not np.all(np.isfinite(poses[i])):
            out.add(i, "finite", f"pose must be finite, got {poses[i].tolist()}")
            bad = True
        for name, val, unit, lo_ok in (
            ("speed", v[i], "m/s", False),
            ("acceleration", acc[i], "m/s^2", False),
            ("blend radius", r[i], "m", True),
        ):
            if not math.isfinite(val) or val < 0 or (val == 0 and not lo_ok):
                need = ">= 0" if lo_ok else "> 0"
                out.add(i, "finite", f"{name} must be finite and {need} {unit}, got {val}")
                bad = True
        if math.isfinite(v[i]) and v[i] > limits.max_tcp_speed_m_s:
            out.add(
                i, "tcp_speed", f"TCP speed {_fmt(v[i])} m/s > {_fmt(limits.max_tcp_speed_m_s)} m/s"
            )
        if math.isfinite(acc[i]) and acc[i] > limits.max_tcp_accel_m_s2:
            out.add(
                i,
                "tcp_accel",
                f"TCP acceleration {_fmt(acc[i])} m/s^2 > {_fmt(limits.max_tcp_accel_m_s2)} m/s^2",
            )
        if bad or not np.all(np.isfinite(poses[i])):
            continue
        T_i = _pose_matrix(poses[i])
        if T_i is None:
            out.add(
                i, "finite", f"rotation vector is not a valid rotation, got {poses[i][3:].tolist()}"
            )
            continue
        axis = _in_box(T_i[:3, 3], limits)
        if axis >= 0:
            _box_error(T_i[:3, 3], axis, limits, i, out)
            continue
        q_i, max_step, chain = _follow_segment(kinematics, limits, T_prev, T_i, q_prev, i, out)
        if q_i is None:
            continue
        length = float(np.linalg.norm(T_i[:3, 3] - T_prev[:3, 3]))
        angle = float(np.linalg.norm(matrix_rotvec(T_prev[:3, :3].T @ T_i[:3, :3])))
        seg_len[i] = length
        if max_step > limits.max_joint_jump_rad:
            steps = np.abs(np.diff(np.asarray(chain), axis=0))
            j = int(np.unravel_index(np.argmax(steps), steps.shape)[1])
            out.add(
                i,
                "joint_jump",
                f"joint {j + 1} jump {_fmt(max_step)} rad > {_fmt(limits.max_joint_jump_rad)} rad",
            )
        # UR moveL: v is the TCP speed; for a pure reorientation the same number is rad/s.
        duration = length / v[i] if length > 1e-6 else angle / v[i]
        seg_dur[i] = duration
        if duration > 0:
            dq = np.abs(np.diff(np.asarray(chain), axis=0)) * (len(chain) - 1) / duration
            j = int(np.argmax(dq.max(axis=0)))
            peak = float(dq.max())
            if peak > limits.max_joint_speed_rad_s:
                out.add(
                    i,
                    "joint_speed",
                    f"joint {j + 1} speed {_fmt(peak)} rad/s > {_fmt(limits.max_joint_speed_rad_s)} rad/s at TCP speed {_fmt(v[i])} m/s",
                )
        for k, qc in enumerate(chain[1:], start=1):
            what = "" if k == len(chain) - 1 else " on the way"
            min_s5 = min(min_s5, abs(math.sin(qc[4])))
            if not check_configuration(qc, kinematics, limits, i, out, what):
                break
        q_sol[i] = q_i
        q_prev, T_prev = q_i, T_i

    _check_blends(toolpath, q_sol, seg_len, out)
    ok = not out.errors
    return ValidationReport(
        ok,
        out.errors,
        q_sol,
        seg_len,
        seg_dur,
        min_s5 if math.isfinite(min_s5) else math.nan,
        out.truncated,
    )


def _pose_matrix(pose: Array) -> Array | None:
    if np.linalg.norm(pose[3:]) > 1e6:
        return None
    T = np.eye(4)
    T[:3, :3] = rotvec_matrix(pose[3:])
    T[:3, 3] = pose[:3]
    return T


def _check_blends(toolpath: Toolpath, q_sol: Array, seg_len: Array, out: _Collector) -> None:
    """r_i <= half the shorter adjacent segment; r_i + r_{i+1} <= the segment between them."""
    n = len(toolpath)
    r = toolpath.blend_radii
    positions = toolpath.positions
    if not np.all(np.isfinite(r)) or not np.all(np.isfinite(positions)):
        return  # reported per waypoint already
    if r[-1] > 0:
        out.add(
            n - 1,
            "blend",
            f"blend radius {_fmt(r[-1])} m at the last waypoint, expected 0 (UR stops there)",
        )
    # segment i+1 runs from waypoint i to i+1; seg_len[0] is the approach from the start pose.
    out_len = np.linalg.norm(np.diff(positions, axis=0), axis=1)
    for i in range(n - 1):
        if r[i] <= 0:
            continue
        len_in = seg_len[i]
        len_out = float(out_len[i])
        shorter = min(len_in, len_out) if math.isfinite(len_in) else len_out
        if r[i] > 0.5 * shorter + 1e-12:
            out.add(
                i,
                "blend",
                f"blend radius {_fmt(r[i])} m > half the shorter adjacent segment {_fmt(0.5 * shorter)} m",
            )
        if r[i] + r[i + 1] > len_out + 1e-12:
            out.add(
                i,
                "blend",
                f"blend radii {_fmt(r[i])} + {_fmt(r[i + 1])} m (waypoints {i}, {i + 1}) > segment length {_fmt(len_out)} m",
            )


def validate_joint_move(
    q_target: ArrayLike,
    kinematics: UR5eKinematics,
    limits: RobotLimits,
    q_start: ArrayLike,
    speed: float,
    accel: float,
) -> ValidationReport:
    """Check a moveJ: finite, joint limits, joint speed/accel, and the TCP inside the box along
    the joint-space line (sampled at 0.05 rad steps). ``waypoint`` 0 is the target."""
    out = _Collector(20)
    qt = np.asarray(q_target, dtype=np.float64).reshape(-1)
    q_sol = np.full((1, 6), np.nan)
    nan1 = np.full(1, np.nan)
    q0 = check_start(q_start, kinematics, out)
    if qt.shape != (6,) or not np.all(np.isfinite(qt)):
        out.add(0, "finite", f"target must be 6 finite joint angles, got {qt.tolist()}")
    if not (math.isfinite(speed) and speed > 0):
        out.add(0, "finite", f"joint speed must be finite and > 0 rad/s, got {speed}")
    elif speed > limits.max_joint_speed_rad_s:
        out.add(
            0,
            "joint_speed",
            f"joint speed {_fmt(speed)} rad/s > {_fmt(limits.max_joint_speed_rad_s)} rad/s",
        )
    if not (math.isfinite(accel) and accel > 0):
        out.add(0, "finite", f"joint acceleration must be finite and > 0 rad/s^2, got {accel}")
    elif accel > limits.max_joint_accel_rad_s2:
        out.add(
            0,
            "joint_accel",
            f"joint acceleration {_fmt(accel)} rad/s^2 > {_fmt(limits.max_joint_accel_rad_s2)} rad/s^2",
        )
    if out.errors or q0 is None:
        return ValidationReport(False, out.errors, q_sol, nan1, nan1, math.nan)
    lim = np.asarray(kinematics.joint_limits)
    for j in range(6):
        if abs(qt[j]) > lim[j] + 1e-9:
            out.add(
                0, "joint_limit", f"joint {j + 1} at {_fmt(qt[j])} rad outside +-{_fmt(lim[j])} rad"
            )
    if out.errors:
        return ValidationReport(False, out.errors, q_sol, nan1, nan1, math.nan)
    span = float(np.max(np.abs(qt - q0)))
    steps = max(1, math.ceil(span / 0.05))
    for k in range(1, steps + 1):
        q = q0 + (qt - q0) * (k / steps)
        p = kinematics.fk(q)[:3, 3]
        axis = _in_box(p, limits)
        if axis >= 0:
            _box_error(
                p,
                axis,
                limits,
                0,
                out,
                "" if k == steps else f" on the way ({k / steps:.0%} of the move)",
            )
            break
    q_sol[0] = qt
    duration = np.array([trapezoid_duration(span, speed, accel)])
    p0, p1 = kinematics.fk(q0)[:3, 3], kinematics.fk(qt)[:3, 3]
    return ValidationReport(
        not out.errors,
        out.errors,
        q_sol,
        np.array([np.linalg.norm(p1 - p0)]),
        duration,
        abs(math.sin(qt[4])),
        out.truncated,
    )


def trapezoid_duration(distance: float, v_max: float, a_max: float) -> float:
    """Time of a rest-to-rest trapezoidal (or triangular) profile over ``distance``."""
    d = abs(distance)
    if d == 0:
        return 0.0
    d_acc = v_max * v_max / a_max
    if d >= d_acc:
        return d / v_max + v_max / a_max
    return 2.0 * math.sqrt(d / a_max)
