"""A loopback UR controller emulator for driving the real ur_rtde 1.6.5 client in tests.

Test infrastructure only: production code never imports this module.

It runs in a separate process (``EmulatorProcess``) because ur_rtde's pybind constructors hold
the GIL while they wait for the controller; an emulator thread in the same interpreter would
never get to answer. It binds 127.0.0.1 only, on the controller's fixed ports:

- RTDE, 30004. Packets: header ``>HB`` (size including the header, type), then the payload.
  V request protocol version (>H) -> accepted (B); v controller version -> 4 x >I;
  O setup outputs (>d frequency + comma-separated names) -> recipe id (B) + types;
  I setup inputs (names) -> recipe id + types; S start / P pause -> accepted (B);
  U data package: recipe id (B) + packed values, both directions.
- Dashboard, 29999: a welcome line, then one answer line per command line.
- Script, 30003: receives the control script ur_rtde uploads. ``moveL(path)`` re-uploads the
  script with the path injected as ``movel(p[...],a=..,v=..,r=..)`` lines; the emulator parses
  them and runs them on command 45 (MOVE_PATH).

It plays the part of ur_rtde's control script: input_int_register_0 is the command (1 moveJ,
3 moveL, 45 move path, 33 stopL, 34 stopJ, 29 set TCP, 17 set payload, 255 stop script),
input_double_register_0.. the arguments; output_int_register_0 = 1 ready for a command,
0 busy, 2 done (back to 1 once the client clears the command register).
robot_status_bits bit 1 = program running; runtime_state 2 = PLAYING;
safety_status_bits bit 2 = protective stop, bit 7 = emergency stop.

Motion is simple and deterministic: moveJ interpolates joints, moveL and paths the TCP at the
commanded speed (blends are logged, not rounded); actual_q follows by IK. ``time_scale``
speeds everything up (2.0 = twice as fast) so tests stay short.

Fault modes (``EmulatorProcess.set_fault``):
``protective_stop_after_s`` / ``emergency_stop_after_s`` (seconds into the next motion),
``script_never_starts`` (accepts the script, never reports it running),
``drop_connection_after_s`` (closes every connection that many seconds into the next motion
and refuses new ones until ``clear_faults``).

Every sample of motion and every command is logged with ``time.monotonic()`` (one clock for
all processes on Linux), so a test can prove that nothing moved after a stop.
"""

from __future__ import annotations

import contextlib
import math
import multiprocessing as mp
import re
import socket
import struct
import threading
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

HOST = "127.0.0.1"
RTDE_PORT = 30004
DASHBOARD_PORT = 29999
SCRIPT_PORT = 30003
PORTS = (RTDE_PORT, DASHBOARD_PORT, SCRIPT_PORT)

CONTROLLER_VERSION = (5, 11, 1, 108318)  # an e-Series: ur_rtde then runs at 500 Hz
# The emulator sends data packages at most this often; the client's logic does not depend on
# the rate, and 2 cores are shared with the rest of the suite.
MAX_SEND_HZ = 250.0
TICK_S = 0.004
SETTLE_S = 0.012

# RTDE types: name -> struct format
_TYPES = {
    "BOOL": "?",
    "UINT8": "B",
    "UINT32": "I",
    "UINT64": "Q",
    "INT32": "i",
    "DOUBLE": "d",
    "VECTOR3D": "3d",
    "VECTOR6D": "6d",
    "VECTOR6INT32": "6i",
    "VECTOR6UINT32": "6I",
}

_OUTPUT_TYPES: dict[str, str] = {
    "timestamp": "DOUBLE",
    "target_q": "VECTOR6D",
    "target_qd": "VECTOR6D",
    "target_qdd": "VECTOR6D",
    "target_current": "VECTOR6D",
    "target_moment": "VECTOR6D",
    "actual_q": "VECTOR6D",
    "actual_qd": "VECTOR6D",
    "actual_current": "VECTOR6D",
    "actual_current_window": "VECTOR6D",
    "joint_control_output": "VECTOR6D",
    "actual_TCP_pose": "VECTOR6D",
    "actual_TCP_speed": "VECTOR6D",
    "actual_TCP_force": "VECTOR6D",
    "target_TCP_pose": "VECTOR6D",
    "target_TCP_speed": "VECTOR6D",
    "actual_digital_input_bits": "UINT64",
    "joint_temperatures": "VECTOR6D",
    "actual_execution_time": "DOUBLE",
    "robot_mode": "INT32",
    "joint_mode": "VECTOR6INT32",
    "safety_mode": "INT32",
    "safety_status": "INT32",
    "actual_tool_accelerometer": "VECTOR3D",
    "speed_scaling": "DOUBLE",
    "target_speed_fraction": "DOUBLE",
    "actual_momentum": "DOUBLE",
    "actual_main_voltage": "DOUBLE",
    "actual_robot_voltage": "DOUBLE",
    "actual_robot_current": "DOUBLE",
    "actual_joint_voltage": "VECTOR6D",
    "actual_digital_output_bits": "UINT64",
    "runtime_state": "UINT32",
    "elbow_position": "VECTOR3D",
    "elbow_velocity": "VECTOR3D",
    "robot_status_bits": "UINT32",
    "safety_status_bits": "UINT32",
    "analog_io_types": "UINT32",
    "standard_analog_input0": "DOUBLE",
    "standard_analog_input1": "DOUBLE",
    "standard_analog_output0": "DOUBLE",
    "standard_analog_output1": "DOUBLE",
    "io_current": "DOUBLE",
    "tool_mode": "UINT32",
    "tool_analog_input_types": "UINT32",
    "tool_analog_input0": "DOUBLE",
    "tool_analog_input1": "DOUBLE",
    "tool_output_voltage": "INT32",
    "tool_output_current": "DOUBLE",
    "tool_temperature": "DOUBLE",
    "tcp_force_scalar": "DOUBLE",
    "output_bit_registers0_to_31": "UINT32",
    "output_bit_registers32_to_63": "UINT32",
    "input_bit_registers0_to_31": "UINT32",
    "input_bit_registers32_to_63": "UINT32",
    "payload": "DOUBLE",
    "payload_cog": "VECTOR3D",
    "payload_inertia": "VECTOR6D",
    "script_control_line": "UINT32",
    "ft_raw_wrench": "VECTOR6D",
    "joint_position_deviation_ratio": "DOUBLE",
    "collision_detection_ratio": "DOUBLE",
    "time_scale_source": "INT32",
}

_INPUT_TYPES: dict[str, str] = {
    "speed_slider_mask": "UINT32",
    "speed_slider_fraction": "DOUBLE",
    "standard_digital_output_mask": "UINT8",
    "standard_digital_output": "UINT8",
    "configurable_digital_output_mask": "UINT8",
    "configurable_digital_output": "UINT8",
    "tool_digital_output_mask": "UINT8",
    "tool_digital_output": "UINT8",
    "standard_analog_output_mask": "UINT8",
    "standard_analog_output_type": "UINT8",
    "standard_analog_output_0": "DOUBLE",
    "standard_analog_output_1": "DOUBLE",
    "input_bit_registers0_to_31": "UINT32",
    "input_bit_registers32_to_63": "UINT32",
    "external_force_torque": "VECTOR6D",
}


def _output_type(name: str) -> str | None:
    if name in _OUTPUT_TYPES:
        return _OUTPUT_TYPES[name]
    if re.fullmatch(r"(output|input)_int_register_\d+", name):
        return "INT32"
    if re.fullmatch(r"(output|input)_double_register_\d+", name):
        return "DOUBLE"
    if re.fullmatch(r"(output|input)_bit_register_\d+", name):
        return "BOOL"
    return None


def _input_type(name: str) -> str | None:
    if name in _INPUT_TYPES:
        return _INPUT_TYPES[name]
    if re.fullmatch(r"input_int_register_\d+", name):
        return "INT32"
    if re.fullmatch(r"input_double_register_\d+", name):
        return "DOUBLE"
    if re.fullmatch(r"input_bit_register_\d+", name):
        return "BOOL"
    return None


def _fmt_of(types: list[str]) -> str:
    return ">" + "".join(_TYPES[t] for t in types)


_MOVEL_RE = re.compile(
    r"movel\(p\[([^\]]+)\]\s*,\s*a\s*=\s*([-+0-9.eE]+)\s*,\s*v\s*=\s*([-+0-9.eE]+)\s*,\s*r\s*=\s*([-+0-9.eE]+)\s*\)"
)


def parse_movel_lines(script: str) -> list[list[float]]:
    """``movel(p[x,y,z,rx,ry,rz],a=A,v=V,r=R)`` lines -> rows [x, y, z, rx, ry, rz, v, a, r]."""
    rows = []
    for m in _MOVEL_RE.finditer(script):
        pose = [float(x) for x in m.group(1).split(",")]
        a, v, r = float(m.group(2)), float(m.group(3)), float(m.group(4))
        rows.append([*pose, v, a, r])
    return rows


# --------------------------------------------------------------------------- controller model
@dataclass
class _Faults:
    protective_stop_after_s: float | None = None
    emergency_stop_after_s: float | None = None
    script_never_starts: bool = False
    drop_connection_after_s: float | None = None


@dataclass
class _Log:
    commands: list[tuple[float, int]] = field(default_factory=list)
    scripts: list[tuple[float, int, int]] = field(default_factory=list)  # (t, chars, movel lines)
    motion: list[tuple[float, list[float]]] = field(default_factory=list)
    events: list[tuple[float, str]] = field(default_factory=list)
    unknown_names: list[str] = field(default_factory=list)
    dashboard: list[str] = field(default_factory=list)


class Controller:
    """The emulated controller state and its control-script behaviour (one per process)."""

    def __init__(self, time_scale: float = 1.0, q0: list[float] | None = None) -> None:
        # Kinematics only to turn TCP targets into joint angles; imported here so the module
        # can be imported (and ports checked) without the app package.
        from app.robots.ur5e import UR5eKinematics

        self.kin_flange = UR5eKinematics()
        self.tcp_offset = [0.0] * 6
        self.kin = self.kin_flange
        self.lock = threading.RLock()
        self.time_scale = time_scale
        self.q = np.asarray(q0 if q0 is not None else [0.0, -1.5708, 1.5708, -1.5708, -1.5708, 0.0])
        self.inputs: dict[str, Any] = {}
        self.out_int = [0] * 48
        self.out_double = [0.0] * 48
        self.safety_bits = 1  # normal mode
        self.script_running = False
        self.path: list[list[float]] = []
        self.faults = _Faults()
        self.refusing = False
        self.log = _Log()
        self.t0 = time.monotonic()
        self.connections: list[socket.socket] = []
        self._cmd_state = "idle"  # idle | done
        self._motion: _Motion | None = None

    # ---------------------------------------------------------------- outputs
    def value(self, name: str) -> Any:
        st = self.safety_bits
        if name == "timestamp":
            return time.monotonic() - self.t0
        if name in ("actual_q", "target_q"):
            return tuple(self.q)
        if name in ("actual_TCP_pose", "target_TCP_pose"):
            return tuple(self.kin.fk_pose(self.q))
        if name == "robot_status_bits":
            return 1 | (2 if self.script_running else 0)
        if name == "safety_status_bits":
            return st
        if name == "runtime_state":
            return 2 if self.script_running else 1
        if name == "robot_mode":
            return 7  # RUNNING
        if name in ("safety_mode", "safety_status"):
            if st & (1 << 7):
                return 7  # ROBOT_EMERGENCY_STOP
            return 3 if st & (1 << 2) else 1
        if name == "speed_scaling" or name == "target_speed_fraction":
            return 1.0
        if name == "joint_mode":
            return (255,) * 6
        m = re.fullmatch(r"output_int_register_(\d+)", name)
        if m:
            return self.out_int[int(m.group(1))]
        m = re.fullmatch(r"output_double_register_(\d+)", name)
        if m:
            return self.out_double[int(m.group(1))]
        if name in self.inputs:
            return self.inputs[name]
        kind = _output_type(name) or "DOUBLE"
        fmt = _TYPES[kind]
        if fmt[0].isdigit():
            return (0,) * int(fmt[0])
        return False if fmt == "?" else 0

    # ------------------------------------------------------------ script port
    def receive_script(self, text: str) -> None:
        rows = parse_movel_lines(text)
        with self.lock:
            self.log.scripts.append((time.monotonic(), len(text), len(rows)))
            if rows:
                self.path = rows
            if self.faults.script_never_starts:
                self.log.events.append((time.monotonic(), "script ignored (fault)"))
                return
            self.script_running = True
            self._cmd_state = "idle"
            self.out_int[0] = 1
            self.log.events.append((time.monotonic(), "script running"))

    # ---------------------------------------------------------- control loop
    def tick(self) -> None:
        """One step of the emulated control script and motion."""
        with self.lock:
            cmd = int(self.inputs.get("input_int_register_0", 0))
            if not self.script_running:
                return
            if self._motion is not None:
                self._step_motion()
                return
            if cmd == 0:
                if self._cmd_state == "done":
                    self._cmd_state = "idle"
                self.out_int[0] = 1
                return
            if self._cmd_state == "done":
                return  # waiting for the client to clear the command register
            self._start_command(cmd)

    def _d(self, i: int) -> float:
        return float(self.inputs.get(f"input_double_register_{i}", 0.0))

    def _start_command(self, cmd: int) -> None:
        now = time.monotonic()
        self.log.commands.append((now, cmd))
        self.out_int[0] = 0
        if cmd == 1:  # moveJ
            target = np.array([self._d(i) for i in range(6)])
            v = max(self._d(6), 1e-3)
            self._motion = _Motion.joint(self.q, target, v, self.time_scale, now)
        elif cmd == 3:  # moveL
            pose = [self._d(i) for i in range(6)]
            self._motion = _Motion.linear(
                self, [[*pose, max(self._d(6), 1e-4), self._d(7), 0.0]], now
            )
        elif cmd == 45:  # move path
            self._motion = _Motion.linear(self, list(self.path), now)
        elif cmd == 29:  # set TCP
            self.tcp_offset = [self._d(i) for i in range(6)]
            from app.robots.ur5e import UR5eKinematics

            self.kin = UR5eKinematics(tcp_offset=tuple(self.tcp_offset))  # type: ignore[arg-type]
            self._done()
        elif cmd == 255:  # stop script
            self.script_running = False
            self._cmd_state = "idle"
            self.log.events.append((now, "script stopped"))
        else:  # stopL, stopJ, set payload, anything else: acknowledged
            self._done()
        if self._motion is not None:
            self._step_motion()

    def _done(self) -> None:
        self.out_int[0] = 2
        self._cmd_state = "done"

    def _step_motion(self) -> None:
        assert self._motion is not None
        now = time.monotonic()
        elapsed = now - self._motion.t_start
        f = self.faults
        for kind, after in (
            ("protective", f.protective_stop_after_s),
            ("emergency", f.emergency_stop_after_s),
        ):
            if after is not None and elapsed >= after:
                self._safety_stop(kind)
                return
        if f.drop_connection_after_s is not None and elapsed >= f.drop_connection_after_s:
            self.faults.drop_connection_after_s = None
            self.refusing = True
            self._motion = None
            self.script_running = False
            self.log.events.append((now, "connection dropped (fault)"))
            for conn in list(self.connections):
                with contextlib.suppress(OSError):
                    conn.shutdown(socket.SHUT_RDWR)
                    conn.close()
            self.connections.clear()
            return
        q, finished = self._motion.sample(now)
        if q is not None:
            self.q = q
            self.log.motion.append((now, q.tolist()))
        # A real arm decelerates to rest before the script reports done; this emulator stops
        # dead, so it holds still for a few data packages before "done", like a settled arm.
        if finished and now - self._motion.t_start >= self._motion.t_rel[-1] + SETTLE_S:
            self._motion = None
            self._done()

    def _safety_stop(self, kind: str) -> None:
        now = time.monotonic()
        self._motion = None
        self.script_running = False  # a UR program stops on a protective or emergency stop
        if kind == "protective":
            self.safety_bits = (1 << 2) | (1 << 10)
            self.faults.protective_stop_after_s = None
        else:
            self.safety_bits = (1 << 7) | (1 << 6) | (1 << 10)
            self.faults.emergency_stop_after_s = None
        self.log.events.append((now, f"{kind} stop"))

    # --------------------------------------------------------------- dashboard
    def dashboard(self, line: str) -> str:
        cmd = line.strip()
        with self.lock:
            self.log.dashboard.append(cmd)
            low = cmd.lower()
            if low == "running":
                return f"Program running: {'true' if self.script_running else 'false'}"
            if low == "robotmode":
                return "Robotmode: RUNNING"
            if low == "safetystatus" or low == "safetymode":
                if self.safety_bits & (1 << 7):
                    return "Safetystatus: ROBOT_EMERGENCY_STOP"
                if self.safety_bits & (1 << 2):
                    return "Safetystatus: PROTECTIVE_STOP"
                return "Safetystatus: NORMAL"
            if low == "unlock protective stop":
                if self.safety_bits & (1 << 2):
                    self.safety_bits = 1
                    self.log.events.append((time.monotonic(), "protective stop unlocked"))
                return "Protective stop releasing"
            if low == "close safety popup":
                return "closing safety popup"
            if low == "stop":
                self.script_running = False
                self._motion = None
                return "Stopped"
            if low == "programstate":
                return "PLAYING rtde_control" if self.script_running else "STOPPED <unnamed>"
            if low == "polyscopeversion":
                return "URSoftware 5.11.1.108318 (Mar 22 2021)"
            if low == "is in remote control":
                return "true"
            if low == "power on":
                return "Powering on"
            if low == "brake release":
                return "Brake releasing"
            if low == "get serial number":
                return "20205500000"
            if low == "get robot model":
                return "UR5"
            if low.startswith("quit"):
                return "Disconnected"
            return f"could not understand: '{cmd}'"

    def snapshot(self) -> dict[str, Any]:
        with self.lock:
            return {
                "q": self.q.tolist(),
                "safety_status_bits": self.safety_bits,
                "script_running": self.script_running,
                "commands": list(self.log.commands),
                "scripts": list(self.log.scripts),
                "motion": list(self.log.motion),
                "events": list(self.log.events),
                "unknown_names": list(self.log.unknown_names),
                "dashboard": list(self.log.dashboard),
                "path": list(self.path),
                "tcp_offset": list(self.tcp_offset),
            }


class _Motion:
    """A precomputed motion: time stamps and joint samples."""

    def __init__(self, t_rel: np.ndarray, qs: np.ndarray, t_start: float, path_cmd: bool) -> None:
        self.t_rel, self.qs, self.t_start = t_rel, qs, t_start
        self.is_path = path_cmd  # True for moveL and paths (TCP-interpolated)
        self._last = -1

    @staticmethod
    def joint(q0: np.ndarray, q1: np.ndarray, v: float, scale: float, now: float) -> _Motion:
        span = float(np.max(np.abs(q1 - q0)))
        duration = span / v / scale
        n = max(2, math.ceil(duration / TICK_S) + 1)
        t = np.linspace(0.0, duration, n)
        qs = q0 + np.linspace(0.0, 1.0, n)[:, None] * (q1 - q0)
        return _Motion(t, qs, now, False)

    @staticmethod
    def linear(ctl: Controller, rows: list[list[float]], now: float) -> _Motion:
        from calibration.se3 import pose_to_matrix

        q = ctl.q.copy()
        pose = ctl.kin.fk_pose(q)
        times = [0.0]
        qs = [q]
        t = 0.0
        for row in rows:
            target = np.asarray(row[:6])
            v = max(float(row[6]), 1e-4)
            L = float(np.linalg.norm(target[:3] - pose[:3]))
            duration = L / v / ctl.time_scale
            n = max(1, math.ceil(duration / TICK_S))
            for k in range(1, n + 1):
                f = k / n
                p = pose + f * (target - pose)  # rotvec lerp: fine for the small turns in tests
                sol = ctl.kin.ik_nearest(pose_to_matrix(p), q)
                if sol is not None:
                    q = sol
                t += duration / n
                times.append(t)
                qs.append(q)
            pose = target
        return _Motion(np.asarray(times), np.asarray(qs), now, True)

    def sample(self, now: float) -> tuple[np.ndarray | None, bool]:
        elapsed = now - self.t_start
        k = int(np.searchsorted(self.t_rel, elapsed, side="right") - 1)
        k = min(max(k, 0), len(self.t_rel) - 1)
        finished = elapsed >= self.t_rel[-1]
        if k == self._last and not finished:
            return None, False
        self._last = k
        return self.qs[k], finished


# --------------------------------------------------------------------------- servers
def _recv_exact(conn: socket.socket, n: int) -> bytes:
    buf = b""
    while len(buf) < n:
        chunk = conn.recv(n - len(buf))
        if not chunk:
            raise ConnectionError("closed")
        buf += chunk
    return buf


def _send_pkt(conn: socket.socket, kind: bytes, payload: bytes, lock: threading.Lock) -> None:
    with lock:
        conn.sendall(struct.pack(">HB", len(payload) + 3, kind[0]) + payload)


def _rtde_client(ctl: Controller, conn: socket.socket) -> None:
    outputs: dict[int, tuple[list[str], str, float]] = {}
    inputs: dict[int, tuple[list[str], str]] = {}
    send_lock = threading.Lock()
    started = threading.Event()
    closed = threading.Event()

    def sender() -> None:
        while not closed.is_set():
            if not started.is_set():
                started.wait(0.05)
                continue
            freq = min([f for (_, _, f) in outputs.values()] or [MAX_SEND_HZ])
            period = 1.0 / min(max(freq, 1.0), MAX_SEND_HZ)
            try:
                with ctl.lock:
                    packets = []
                    for rid, (names, fmt, _) in outputs.items():
                        vals: list[Any] = []
                        for name in names:
                            v = ctl.value(name)
                            if isinstance(v, tuple):
                                vals.extend(v)
                            else:
                                vals.append(v)
                        packets.append(struct.pack(">B", rid) + struct.pack(fmt, *vals))
                for p in packets:
                    _send_pkt(conn, b"U", p, send_lock)
            except (OSError, struct.error):
                closed.set()
                return
            time.sleep(period)

    th = threading.Thread(target=sender, daemon=True)
    th.start()
    try:
        while True:
            size, kind = struct.unpack(">HB", _recv_exact(conn, 3))
            payload = _recv_exact(conn, size - 3) if size > 3 else b""
            k = chr(kind)
            if k == "V":
                _send_pkt(conn, b"V", b"\x01", send_lock)
            elif k == "v":
                _send_pkt(conn, b"v", struct.pack(">IIII", *CONTROLLER_VERSION), send_lock)
            elif k == "O":
                freq = struct.unpack(">d", payload[:8])[0]
                names = [n for n in payload[8:].decode().split(",") if n]
                types = []
                for n in names:
                    t = _output_type(n)
                    if t is None:
                        ctl.log.unknown_names.append(n)
                        t = "NOT_FOUND"
                    types.append(t)
                rid = len(outputs) + 1
                if "NOT_FOUND" not in types:
                    outputs[rid] = (names, _fmt_of(types), freq)
                else:
                    rid = 0
                _send_pkt(conn, b"O", struct.pack(">B", rid) + ",".join(types).encode(), send_lock)
            elif k == "I":
                names = [n for n in payload.decode().split(",") if n]
                types = []
                for n in names:
                    t = _input_type(n)
                    if t is None:
                        ctl.log.unknown_names.append(n)
                        t = "NOT_FOUND"
                    types.append(t)
                rid = len(inputs) + 1
                if "NOT_FOUND" not in types:
                    inputs[rid] = (names, _fmt_of(types))
                else:
                    rid = 0
                _send_pkt(conn, b"I", struct.pack(">B", rid) + ",".join(types).encode(), send_lock)
            elif k == "S":
                started.set()
                _send_pkt(conn, b"S", b"\x01", send_lock)
            elif k == "P":
                started.clear()
                _send_pkt(conn, b"P", b"\x01", send_lock)
            elif k == "U":
                rid = payload[0]
                if rid in inputs:
                    names, fmt = inputs[rid]
                    vals = struct.unpack(fmt, payload[1:])
                    with ctl.lock:
                        it = iter(vals)
                        for n in names:
                            t = _TYPES[_input_type(n) or "DOUBLE"]
                            if t[0].isdigit():
                                ctl.inputs[n] = tuple(next(it) for _ in range(int(t[0])))
                            else:
                                ctl.inputs[n] = next(it)
                    ctl.tick()  # react at once, as the real script's 500 Hz loop would
    except (ConnectionError, OSError, struct.error, IndexError):
        pass
    finally:
        closed.set()
        with contextlib.suppress(OSError):
            conn.close()


def _dashboard_client(ctl: Controller, conn: socket.socket) -> None:
    try:
        conn.sendall(b"Connected: Universal Robots Dashboard Server\n")
        buf = b""
        while True:
            data = conn.recv(4096)
            if not data:
                return
            buf += data
            while b"\n" in buf:
                line, buf = buf.split(b"\n", 1)
                answer = ctl.dashboard(line.decode(errors="replace"))
                conn.sendall(answer.encode() + b"\n")
    except OSError:
        return
    finally:
        with contextlib.suppress(OSError):
            conn.close()


def _script_client(ctl: Controller, conn: socket.socket) -> None:
    """ur_rtde sends a whole script per upload; a script ends with its ``end`` line and the
    client may keep the connection for the next upload, so split on the top-level def."""
    buf = ""
    try:
        conn.settimeout(0.02)
        while True:
            try:
                data = conn.recv(65536)
                if not data:
                    break
                buf += data.decode(errors="replace")
                continue
            except TimeoutError:
                pass
            if buf:
                ctl.receive_script(buf)
                buf = ""
    except OSError:
        pass
    finally:
        if buf:
            ctl.receive_script(buf)
        with contextlib.suppress(OSError):
            conn.close()


def _serve(ctl: Controller, port: int, handler: Any, stop: threading.Event) -> socket.socket:
    srv = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    srv.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    srv.bind((HOST, port))
    srv.listen(8)
    srv.settimeout(0.1)

    def loop() -> None:
        while not stop.is_set():
            try:
                conn, _ = srv.accept()
            except TimeoutError:
                continue
            except OSError:
                return
            if ctl.refusing:
                conn.close()
                continue
            conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            with ctl.lock:
                ctl.connections.append(conn)
            threading.Thread(target=handler, args=(ctl, conn), daemon=True).start()

    threading.Thread(target=loop, daemon=True).start()
    return srv


def _main(pipe: Any, time_scale: float, q0: list[float] | None) -> None:
    stop = threading.Event()
    try:
        ctl = Controller(time_scale, q0)
        servers = [
            _serve(ctl, RTDE_PORT, _rtde_client, stop),
            _serve(ctl, DASHBOARD_PORT, _dashboard_client, stop),
            _serve(ctl, SCRIPT_PORT, _script_client, stop),
        ]
    except OSError as exc:
        pipe.send(("error", f"{type(exc).__name__}: {exc}"))
        return
    pipe.send(("ready", None))

    def ticker() -> None:
        while not stop.is_set():
            ctl.tick()
            time.sleep(TICK_S)

    threading.Thread(target=ticker, daemon=True).start()
    while True:
        if not pipe.poll(0.1):
            continue
        try:
            method, kwargs = pipe.recv()
        except EOFError:
            break
        if method == "stop":
            pipe.send(("ok", None))
            break
        try:
            if method == "snapshot":
                result: Any = ctl.snapshot()
            elif method == "set_fault":
                with ctl.lock:
                    for k, v in kwargs.items():
                        if not hasattr(ctl.faults, k):
                            raise ValueError(f"unknown fault {k!r}")
                        setattr(ctl.faults, k, v)
                result = None
            elif method == "clear_faults":
                with ctl.lock:
                    ctl.faults = _Faults()
                    ctl.refusing = False
                    ctl.safety_bits = 1
                result = None
            elif method == "set_q":
                with ctl.lock:
                    ctl.q = np.asarray(kwargs["q"], dtype=np.float64)
                result = None
            elif method == "clear_log":
                with ctl.lock:
                    ctl.log = _Log()
                result = None
            else:
                raise ValueError(f"unknown method {method!r}")
            pipe.send(("ok", result))
        except Exception as exc:
            pipe.send(("error", f"{type(exc).__name__}: {exc}"))
    stop.set()
    for s in servers:
        with contextlib.suppress(OSError):
            s.close()
    with ctl.lock:
        for c in ctl.connections:
            with contextlib.suppress(OSError):
                c.close()


class PortsBusyError(RuntimeError):
    """A controller port is already bound (another emulator, or a real service)."""


def ports_free() -> bool:
    for port in PORTS:
        s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind((HOST, port))
        except OSError:
            return False
        finally:
            s.close()
    return True


class EmulatorProcess:
    """Handle on the emulator running in its own process.

    with EmulatorProcess(time_scale=4.0) as emu:
        emu.set_fault(protective_stop_after_s=0.3)
        ...
        emu.snapshot()["motion"]
    """

    def __init__(
        self, time_scale: float = 1.0, q0: list[float] | None = None, start_timeout_s: float = 10.0
    ) -> None:
        self.time_scale = time_scale
        self.q0 = q0
        self.start_timeout_s = start_timeout_s
        self._proc: Any = None
        self._pipe: Any = None
        self._lock = threading.Lock()

    def start(self) -> EmulatorProcess:
        if not ports_free():
            raise PortsBusyError(f"ports {PORTS} on {HOST} are busy")
        ctx = mp.get_context("spawn")
        parent, child = ctx.Pipe()
        self._proc = ctx.Process(target=_main, args=(child, self.time_scale, self.q0), daemon=True)
        self._proc.start()
        self._pipe = parent
        if not parent.poll(self.start_timeout_s):
            self.stop()
            raise RuntimeError("emulator did not start in time")
        status, msg = parent.recv()
        if status != "ready":
            self.stop()
            raise PortsBusyError(f"emulator could not bind: {msg}")
        return self

    def _call(self, method: str, **kwargs: Any) -> Any:
        with self._lock:
            self._pipe.send((method, kwargs))
            if not self._pipe.poll(5.0):
                raise RuntimeError(f"emulator did not answer {method}")
            status, result = self._pipe.recv()
        if status != "ok":
            raise RuntimeError(f"emulator {method}: {result}")
        return result

    def snapshot(self) -> dict[str, Any]:
        return dict(self._call("snapshot"))

    def set_fault(self, **faults: Any) -> None:
        self._call("set_fault", **faults)

    def clear_faults(self) -> None:
        self._call("clear_faults")

    def clear_log(self) -> None:
        self._call("clear_log")

    def set_q(self, q: list[float]) -> None:
        self._call("set_q", q=list(q))

    def stop(self) -> None:
        if self._proc is None:
            return
        with contextlib.suppress(Exception):
            self._call("stop")
        self._proc.join(timeout=3)
        if self._proc.is_alive():
            self._proc.kill()
            self._proc.join(timeout=3)
        self._proc = None

    def __enter__(self) -> EmulatorProcess:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()
