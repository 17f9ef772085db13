"""Robot-layer figures: IK, validation, sim execution, and ur_rtde 1.6.5 against the loopback
emulator (connect, a 50-waypoint path, protective-stop reaction, script that never starts,
no server).

  .venv/bin/python -m bench.run_all --only robot
"""

from __future__ import annotations

import math
import statistics
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]


def _line(p0: np.ndarray, n: int, length: float, speed: float) -> Any:
    from app.planning.toolpath import Toolpath

    poses = np.tile(p0, (n, 1))
    poses[:, 1] += np.linspace(0.0, length, n)
    poses[:, 2] -= 0.02
    poses[:, 0] += 0.01 * np.sin(np.linspace(0, 3 * math.pi, n))
    radii = np.full(n, 0.4 * abs(length) / (n - 1))
    radii[0] = radii[-1] = 0.0
    return Toolpath(poses, speed, 0.5, radii, True, 0)


def _kinematics() -> dict[str, Any]:
    from app.robots.config import RobotLimits
    from app.robots.sim import SimRobot
    from app.robots.ur5e import UR5eKinematics
    from app.robots.validation import validate_toolpath

    kin = UR5eKinematics(tcp_offset=(0, 0, 0.15, 0, 0, 0))
    rng = np.random.default_rng(0)
    qs = rng.uniform(-math.pi, math.pi, (2000, 6))
    Ts = [kin.fk(q) for q in qs]
    t0 = time.perf_counter()
    for T in Ts:
        kin.ik_all(T)
    ik_all_us = (time.perf_counter() - t0) / len(Ts) * 1e6
    t0 = time.perf_counter()
    for T, q in zip(Ts, qs, strict=True):
        kin.ik_nearest(T, q)
    ik_nearest_us = (time.perf_counter() - t0) / len(Ts) * 1e6
    home = np.array([0.0, -1.5708, 1.5708, -1.5708, -1.5708, 0.0])
    path = _line(kin.fk_pose(home), 500, 0.25, 0.05)
    times = []
    for _ in range(3):
        t0 = time.perf_counter()
        rep = validate_toolpath(path, kin, RobotLimits(), home)
        times.append(time.perf_counter() - t0)
    assert rep.ok, rep.summary()
    sim = SimRobot()
    sim.connect()
    t0 = time.perf_counter()
    sim.move_path(path)
    sim_s = time.perf_counter() - t0
    return {
        "ik_all_us": round(ik_all_us, 1),
        "ik_nearest_us": round(ik_nearest_us, 1),
        "validate_500_waypoints_ms": round(1e3 * statistics.median(times), 1),
        "sim_execute_500_waypoints_ms": round(1e3 * sim_s, 1),
        "sim_samples": len(sim.trajectory),
        "sim_motion_s": round(sim.time_s, 3),
    }


def _emulator() -> dict[str, Any]:
    sys.path.insert(0, str(REPO))
    from app.robots.config import URRTDERobotConfig
    from app.robots.errors import ConnectionLostError, ControlScriptError, ProtectiveStopError
    from app.robots.ur_rtde_backend import URRTDERobot
    from tests.support.ur_emulator import EmulatorProcess, ports_free

    if not ports_free():
        return {"skipped": "ports 30004/29999/30003 busy"}
    cfg = URRTDERobotConfig(host="127.0.0.1", tcp_offset=(0, 0, 0.15, 0, 0, 0))
    out: dict[str, Any] = {}
    robot = URRTDERobot(cfg)
    t0 = time.perf_counter()
    try:
        robot.connect()
    except ConnectionLostError:
        out["no_server_error_ms"] = round(1e3 * (time.perf_counter() - t0), 1)
    emu = EmulatorProcess(time_scale=1.0).start()
    try:
        cold = URRTDERobot(cfg)
        t0 = time.perf_counter()
        cold.connect()  # driver started just before: connect waits for it
        out["connect_cold_ms"] = round(1e3 * (time.perf_counter() - t0), 1)
        cold.disconnect()
        robot = URRTDERobot(cfg)
        time.sleep(1.5)  # as in a station: the robot object is made at start-up
        t0 = time.perf_counter()
        robot.connect()
        out["connect_ms"] = round(1e3 * (time.perf_counter() - t0), 1)
        out["ur_rtde_constructors_ms"] = round(
            1e3 * (robot.connect_times_s["receive_s"] + robot.connect_times_s["control_s"]), 1
        )
        p0 = robot.state().tcp_pose
        path = _line(p0, 50, 0.098, 0.1)
        rep = robot.validate(path)
        t0 = time.perf_counter()
        robot.move_path(path)
        out["path_50_waypoints_s"] = round(time.perf_counter() - t0, 3)
        out["path_50_planned_s"] = round(rep.estimated_duration_s, 3)
        emu.set_fault(protective_stop_after_s=0.3)
        try:
            robot.move_path(_line(robot.state().tcp_pose, 50, -0.098, 0.1))
        except ProtectiveStopError:
            t_raised = time.monotonic()
        snap = emu.snapshot()
        t_stop = next(t for t, what in snap["events"] if what == "protective stop")
        out["protective_stop_reaction_ms"] = round(1e3 * (t_raised - t_stop), 1)
        out["motion_samples_after_stop"] = sum(1 for t, _ in snap["motion"] if t > t_stop)
        robot.disconnect()
        emu.clear_faults()
        emu.set_fault(script_never_starts=True)
        robot = URRTDERobot(cfg)
        t0 = time.perf_counter()
        try:
            robot.connect()
        except ControlScriptError:
            out["script_never_starts_error_s"] = round(time.perf_counter() - t0, 2)
    finally:
        emu.stop()
    return out


def main(out_dir: Path) -> dict[str, Any]:
    result: dict[str, Any] = {"kinematics": _kinematics()}
    try:
        import rtde_control  # noqa: F401
    except ImportError:
        result["emulator"] = {"skipped": "ur_rtde not installed"}
    else:
        result["emulator"] = _emulator()
    return result


if __name__ == "__main__":
    import json

    print(json.dumps(main(Path("bench/results")), indent=2))
