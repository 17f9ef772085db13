"""The simulated UR5e: a real backend with the same validation as the ur_rtde one.

What it models, and why that is enough for the simulated station:

- kinematics: UR5e DH FK and the closed-form IK (``ur5e.py``), joint limits;
- timing: a moveJ is a synchronised trapezoid in joint space; a moveL or a blended path is a
  velocity profile along the TCP's arc length, limited by each move's speed, accelerating and
  braking at the move's acceleration, stopping only where the blend radius is 0 (as a UR
  controller does). A blend replaces the corner by a quadratic Bezier curve from r before the
  waypoint to r after it, which is close to the parabolic blend UR executes;
- an executed-trajectory log (``trajectory``): time, q, TCP pose and tool state, sampled at most
  ``sample_step_m`` apart in space and ``sample_period_s`` in time. The simulated station
  removes flash where the tool actually passed, from this log;
- faults injected for cycle tests (``inject_fault``): a protective stop, an emergency stop or a
  lost connection at a given simulated time; the motion is cut there and the typed error raised.

Time is a virtual clock (``time_s``); with ``realtime_factor`` > 0 each move also sleeps for
its duration times that factor, for demos.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation, Slerp

from app.planning.toolpath import Toolpath
from app.robots.config import SimRobotConfig
from app.robots.errors import ConnectionLostError, EmergencyStopError, ProtectiveStopError
from app.robots.robot import Robot, RobotState, SafetyState, single_move
from app.robots.ur5e import JOINT_LIMITS_RAD, UR5eKinematics, rotvec_matrix
from app.robots.validation import ValidationReport

Array = NDArray[np.float64]

FAULT_KINDS = ("protective_stop", "emergency_stop", "connection_lost")


@dataclass(frozen=True)
class TrajectorySamples:
    """Executed samples. t (k,) s; q (k, 6) rad; tcp_pose (k, 6) UR poses; tool_on (k,) bool;
    move (k,) int: which motion command produced the sample (0, 1, ...); waypoint (k,) int: the
    index, in that command's path, of the waypoint being run to (-1 for a joint move)."""

    t: Array
    q: Array
    tcp_pose: Array
    tool_on: NDArray[np.bool_]
    move: NDArray[np.int64]
    waypoint: NDArray[np.int64]

    @property
    def tcp_positions(self) -> Array:
        return self.tcp_pose[:, :3]

    def __len__(self) -> int:
        return int(self.t.shape[0])


class TrajectoryLog:
    """Append-only log of executed motion. ``mark()`` then ``since(mark)`` gives one pass."""

    def __init__(self) -> None:
        self._chunks: list[TrajectorySamples] = []
        self._cache: TrajectorySamples | None = None
        self._n = 0

    def append(self, chunk: TrajectorySamples) -> None:
        if len(chunk):
            self._chunks.append(chunk)
            self._n += len(chunk)
            self._cache = None

    def __len__(self) -> int:
        return self._n

    def mark(self) -> int:
        return self._n

    def samples(self) -> TrajectorySamples:
        if self._cache is None:
            if not self._chunks:
                self._cache = TrajectorySamples(
                    np.zeros(0),
                    np.zeros((0, 6)),
                    np.zeros((0, 6)),
                    np.zeros(0, bool),
                    np.zeros(0, np.int64),
                    np.zeros(0, np.int64),
                )
            else:
                self._cache = TrajectorySamples(
                    np.concatenate([c.t for c in self._chunks]),
                    np.concatenate([c.q for c in self._chunks]),
                    np.concatenate([c.tcp_pose for c in self._chunks]),
                    np.concatenate([c.tool_on for c in self._chunks]),
                    np.concatenate([c.move for c in self._chunks]),
                    np.concatenate([c.waypoint for c in self._chunks]),
                )
                self._chunks = [self._cache]
        return self._cache

    def since(self, mark: int) -> TrajectorySamples:
        s = self.samples()
        return TrajectorySamples(
            s.t[mark:],
            s.q[mark:],
            s.tcp_pose[mark:],
            s.tool_on[mark:],
            s.move[mark:],
            s.waypoint[mark:],
        )

    def clear(self) -> None:
        self._chunks, self._cache, self._n = [], None, 0


@dataclass
class _Fault:
    kind: str
    at_time_s: float


class SimRobot(Robot):
    """Simulated UR5e (``type: sim``)."""

    name = "sim robot"

    def __init__(self, config: SimRobotConfig | None = None) -> None:
        cfg = config or SimRobotConfig()
        limits = JOINT_LIMITS_RAD
        super().__init__(
            UR5eKinematics(tcp_offset=cfg.tcp_offset, joint_limits=tuple(limits.tolist())),
            cfg.limits,
        )
        self.config = cfg
        self._connected = False
        self._q = np.asarray(cfg.home_q, dtype=np.float64)
        self._t = 0.0
        self._safety = SafetyState.NORMAL
        self._faults: list[_Fault] = []
        self._moves = 0
        self.trajectory = TrajectoryLog()
        # Optional: the tool's real state (e.g. ``lambda: tool.running``), ANDed into the log.
        self.tool_state_source: Callable[[], bool] | None = None
        # Every command the backend executed, for tests and the run record.
        self.command_log: list[tuple[str, float]] = []

    # ------------------------------------------------------------- lifecycle
    @property
    def is_connected(self) -> bool:
        return self._connected

    def connect(self) -> None:
        self._connected = True

    def disconnect(self) -> None:
        self._connected = False

    @property
    def time_s(self) -> float:
        """The simulated clock (s)."""
        return self._t

    def set_joint_positions(self, q: ArrayLike) -> None:
        """Place the arm (test and station setup), as if jogged there."""
        self._q = np.asarray(q, dtype=np.float64).reshape(6).copy()

    # --------------------------------------------------------------- faults
    def inject_fault(
        self, kind: str, *, at_time_s: float | None = None, after_s: float | None = None
    ) -> None:
        """Raise ``kind`` (protective_stop, emergency_stop, connection_lost) when the simulated
        clock reaches ``at_time_s``, or ``after_s`` from now."""
        if kind not in FAULT_KINDS:
            raise ValueError(f"fault kind must be one of {FAULT_KINDS}, got {kind!r}")
        if (at_time_s is None) == (after_s is None):
            raise ValueError("give exactly one of at_time_s or after_s")
        t = at_time_s if at_time_s is not None else self._t + float(after_s or 0.0)
        self._faults.append(_Fault(kind, float(t)))
        self._faults.sort(key=lambda f: f.at_time_s)

    def _unlock_protective_stop(self) -> None:
        if self._safety is SafetyState.PROTECTIVE_STOP:
            self._safety = SafetyState.NORMAL

    def release_emergency_stop(self) -> None:
        """The cell's e-stop was released (simulated operator action)."""
        if self._safety is SafetyState.EMERGENCY_STOP:
            self._safety = SafetyState.NORMAL

    # ----------------------------------------------------------------- state
    def _state(self) -> RobotState:
        flange = self.kinematics.fk_flange(self._q)
        return RobotState(
            q=self._q.copy(),
            tcp_pose=self.kinematics.fk_pose(self._q),
            base_from_flange=flange,
            safety=self._safety,
            program_running=self._connected,
            time_s=self._t,
        )

    def _stop(self, decel: float) -> None:
        self.command_log.append(("stop", self._t))  # motion is synchronous: nothing is moving

    # ---------------------------------------------------------------- motion
    def _tool_on(self, commanded: NDArray[np.bool_]) -> NDArray[np.bool_]:
        if self.tool_state_source is None:
            return commanded
        return commanded & bool(self.tool_state_source())

    def _execute(
        self,
        t_rel: Array,
        q: Array,
        tool_on: NDArray[np.bool_],
        kind: str,
        waypoint: NDArray[np.int64] | None = None,
    ) -> None:
        """Log the samples, honouring an injected fault inside the move's time span."""
        t_abs = self._t + t_rel
        if waypoint is None:
            waypoint = np.full(len(t_abs), -1, np.int64)
        fault = self._faults[0] if self._faults and self._faults[0].at_time_s <= t_abs[-1] else None
        if fault is not None:
            keep = t_abs <= max(fault.at_time_s, t_abs[0])
            t_abs, q, tool_on, waypoint = t_abs[keep], q[keep], tool_on[keep], waypoint[keep]
        self.command_log.append((kind, self._t))
        tcp = self.kinematics.fk_pose_many(q)
        moves = np.full(len(t_abs), self._moves, np.int64)
        self.trajectory.append(TrajectorySamples(t_abs, q, tcp, tool_on, moves, waypoint))
        self._moves += 1
        duration = (t_abs[-1] - self._t) if len(t_abs) else 0.0
        if self.config.realtime_factor > 0 and duration > 0:
            time.sleep(duration * self.config.realtime_factor)
        if len(q):
            self._q = q[-1].copy()
        if fault is None:
            self._t = float(self._t + t_rel[-1])
            return
        self._faults.pop(0)
        self._t = max(self._t, fault.at_time_s)
        at = f"at t = {fault.at_time_s:.3f} s during {kind}"
        if fault.kind == "protective_stop":
            self._safety = SafetyState.PROTECTIVE_STOP
            raise ProtectiveStopError(
                f"{self.name}: protective stop {at}; check the cell, then call unlock_protective_stop()"
            )
        if fault.kind == "emergency_stop":
            self._safety = SafetyState.EMERGENCY_STOP
            raise EmergencyStopError(f"{self.name}: emergency stop {at}")
        self._connected = False
        raise ConnectionLostError(f"{self.name}: connection lost {at}")

    def _sample_period(self, v_max: float) -> float:
        return min(self.config.sample_period_s, self.config.sample_step_m / max(v_max, 1e-9))

    def _move_joints(self, q: Array, speed: float, accel: float) -> None:
        q0 = self._q.copy()
        span = float(np.max(np.abs(q - q0)))
        duration, s_of_t = _trapezoid(span, speed, accel)
        # TCP speed of a joint move is not bounded by the command; sample by time and by the
        # fastest joint at 1 mrad per mm of reach (~1 m arm) to keep spatial density.
        dt = min(self.config.sample_period_s, self.config.sample_step_m / max(speed, 1e-9))
        t = (
            np.linspace(0.0, duration, max(2, math.ceil(duration / dt) + 1))
            if duration > 0
            else np.zeros(1)
        )
        frac = s_of_t(t) / span if span > 0 else np.ones_like(t)
        qs = q0 + frac[:, None] * (q - q0)
        self._execute(t, qs, self._tool_on(np.zeros(len(t), bool)), "moveJ")

    def _move_linear(
        self, pose: Array, speed: float, accel: float, report: ValidationReport
    ) -> None:
        path = single_move(pose, speed, accel)
        self._run_path(path, report, "moveL")

    def _move_path(self, toolpath: Toolpath, report: ValidationReport) -> None:
        self._run_path(toolpath, report, "movePath")

    def _run_path(self, toolpath: Toolpath, report: ValidationReport, kind: str) -> None:
        start_pose = self.kinematics.fk_pose(self._q)
        prof = plan_path_profile(
            start_pose, toolpath, self._sample_period(float(np.max(toolpath.speeds)))
        )
        qs = np.empty((len(prof.t), 6))
        q_ref = self._q.copy()
        refs = report.joint_solutions
        for k in range(len(prof.t)):
            T = np.eye(4)
            T[:3, :3] = rotvec_matrix(prof.rotvec[k])
            T[:3, 3] = prof.position[k]
            sol = self.kinematics.ik_nearest(T, q_ref)
            if sol is None:  # cannot happen for a validated path; keep the chosen waypoint q
                sol = refs[min(int(prof.segment[k]), len(refs) - 1)]
            qs[k] = sol
            q_ref = sol
        qs[-1] = refs[-1]  # end exactly in the validated configuration
        waypoint = np.clip(prof.segment, 0, len(toolpath) - 1).astype(np.int64)
        commanded = toolpath.tool_on[waypoint]
        self._execute(prof.t, qs, self._tool_on(commanded), kind, waypoint)


def _trapezoid(
    distance: float, v_max: float, a_max: float
) -> tuple[float, Callable[[Array], Array]]:
    """Duration and s(t) of a rest-to-rest trapezoid over ``distance`` (>= 0)."""
    d = abs(distance)
    if d == 0:
        return 0.0, lambda t: np.zeros_like(t)
    t_acc = v_max / a_max
    if d < v_max * t_acc:  # triangular: never reaches v_max
        t_acc = math.sqrt(d / a_max)
        v_peak = a_max * t_acc
        t_flat = 0.0
    else:
        v_peak = v_max
        t_flat = (d - v_max * t_acc) / v_max
    total = 2 * t_acc + t_flat

    def s_of_t(t: Array) -> Array:
        t = np.clip(t, 0.0, total)
        acc = 0.5 * a_max * np.minimum(t, t_acc) ** 2
        flat = v_peak * np.clip(t - t_acc, 0.0, t_flat)
        t_dec = np.clip(t - t_acc - t_flat, 0.0, t_acc)
        dec = v_peak * t_dec - 0.5 * a_max * t_dec**2
        out: Array = acc + flat + dec
        return out

    return total, s_of_t


@dataclass(frozen=True)
class PathProfile:
    """Time-sampled TCP motion: t (k,), position (k, 3), rotvec (k, 3), segment (k,) index of
    the move (into waypoint i) each sample belongs to."""

    t: Array
    position: Array
    rotvec: Array
    segment: NDArray[np.int64]


def plan_path_profile(
    start_pose: ArrayLike, toolpath: Toolpath, dt: float, ds: float = 2.5e-4
) -> PathProfile:
    """Time the blended path from ``start_pose`` through the toolpath's waypoints.

    Geometry is sampled every ``ds`` metres (pure reorientations count 1 rad as 1 m, as UR's
    moveL takes v as rad/s for them), a speed limit attached to each sample, a forward-backward
    pass gives the fastest profile that respects each move's acceleration and stops at every
    waypoint with blend radius 0; it is then resampled every ``dt`` seconds."""
    p0 = np.asarray(start_pose, dtype=np.float64).reshape(6)
    P = np.vstack([p0[:3], toolpath.positions])
    rots = Rotation.from_rotvec(np.vstack([p0[3:], toolpath.poses[:, 3:]]))
    n = len(toolpath)
    seg_vec = np.diff(P, axis=0)
    seg_len = np.linalg.norm(seg_vec, axis=1)
    seg_ang = np.array([(rots[i].inv() * rots[i + 1]).magnitude() for i in range(n)])
    eff_len = np.where(seg_len > 1e-6, seg_len, seg_ang)
    unit = np.divide(
        seg_vec, seg_len[:, None], out=np.zeros_like(seg_vec), where=seg_len[:, None] > 1e-6
    )
    r = np.where(seg_len > 1e-6, toolpath.blend_radii, 0.0)
    r[-1] = 0.0

    pts: list[Array] = []  # dense positions
    prog: list[Array] = []  # progress parameter u in [i, i+1] for move i (into waypoint i)
    vlim: list[Array] = []
    stop_after: list[bool] = []  # whether the chunk ends at a full stop
    for i in range(n):
        r_in = r[i - 1] if i > 0 else 0.0
        r_out = r[i] if i < n - 1 and seg_len[i + 1 if i + 1 < n else i] > 1e-6 else 0.0
        L = seg_len[i]
        # straight part of move i from (P_i + r_in * u) to (P_{i+1} - r_out * u)
        a_s = r_in / L if L > 1e-6 else 0.0
        b_s = 1.0 - (r_out / L if L > 1e-6 else 0.0)
        m = max(2, math.ceil(eff_len[i] * (b_s - a_s) / ds) + 1)
        f = np.linspace(a_s, b_s, m)
        pts.append(P[i] + f[:, None] * seg_vec[i])
        prog.append(i + f)
        vlim.append(np.full(m, toolpath.speeds[i]))
        if r_out > 0 and i < n - 1:
            # quadratic Bezier A -> P_{i+1} -> B
            A = P[i + 1] - r_out * unit[i]
            B = P[i + 1] + r_out * unit[i + 1]
            mb = max(3, math.ceil(2 * r_out / ds) + 1)
            w = np.linspace(0.0, 1.0, mb)[1:-1]
            curve = (
                ((1 - w) ** 2)[:, None] * A
                + (2 * w * (1 - w))[:, None] * P[i + 1]
                + (w**2)[:, None] * B
            )
            pts.append(curve)
            u_a = i + 1 - r_out / L
            u_b = i + 1 + r_out / seg_len[i + 1]
            prog.append(u_a + w * (u_b - u_a))
            vlim.append(np.full(len(w), min(toolpath.speeds[i], toolpath.speeds[i + 1])))
            stop_after.append(False)
        else:
            stop_after.append(True)
    # Build arrays, marking stop indices.
    X = np.vstack(pts)
    U = np.concatenate(prog)
    V = np.concatenate(vlim)
    seg_of = np.clip(np.floor(U - 1e-12).astype(np.int64), 0, n - 1)
    A_of = toolpath.accelerations[seg_of]
    # Arc-length increments; a pure-rotation stretch advances by its angle.
    dpos = np.linalg.norm(np.diff(X, axis=0), axis=1)
    du = np.diff(U)
    drot = du * seg_ang[seg_of[1:]]
    dS = np.where(seg_len[seg_of[1:]] > 1e-6, dpos, drot)
    S = np.concatenate([[0.0], np.cumsum(dS)])
    # Stops: start, and the end of each move with r = 0 (where U is an integer and stop_after).
    stops = np.zeros(len(U), bool)
    stops[0] = stops[-1] = True
    for i in range(n):
        if r[i] == 0.0:
            stops[np.isclose(U, i + 1.0, atol=1e-12)] = True
    v = np.where(stops, 0.0, V)
    for k in range(1, len(v)):  # forward: accelerate
        v[k] = min(v[k], math.sqrt(v[k - 1] ** 2 + 2 * A_of[k] * dS[k - 1]))
    for k in range(len(v) - 2, -1, -1):  # backward: brake
        v[k] = min(v[k], math.sqrt(v[k + 1] ** 2 + 2 * A_of[k] * dS[k]))
    # time: trapezoidal rule on 1/v, exact for constant acceleration between samples.
    vsum = v[1:] + v[:-1]
    dT = np.where(vsum > 1e-12, 2 * dS / np.maximum(vsum, 1e-12), 0.0)
    T = np.concatenate([[0.0], np.cumsum(dT)])
    total = float(T[-1])
    t_s = np.linspace(0.0, total, max(2, math.ceil(total / dt) + 1)) if total > 0 else np.zeros(1)
    # Include the instants the arm stands at a waypoint (blend radius 0) exactly.
    t_s = np.unique(np.concatenate([t_s, T[stops]]))
    keep = np.concatenate([[True], np.diff(T) > 0])
    Tk, Sk = T[keep], S[keep]
    s_s = np.interp(t_s, Tk, Sk)
    pos = np.column_stack([np.interp(s_s, Sk, X[keep, j]) for j in range(3)])
    u_s = np.interp(s_s, Sk, U[keep])
    slerp = Slerp(np.arange(n + 1, dtype=np.float64), rots)
    rv = slerp(np.clip(u_s, 0.0, float(n))).as_rotvec()
    seg = np.clip(np.floor(u_s - 1e-9).astype(np.int64), 0, n - 1)
    return PathProfile(t_s, pos, rv, seg)
