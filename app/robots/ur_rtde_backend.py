"""The real UR5e over ur_rtde 1.6.5 (``type: ur_rtde``).

ur_rtde's RTDEControlInterface and RTDEReceiveInterface run in a driver process
(``ur_rtde_driver``; the reasons are there); the dashboard client runs here. Every ``False``
ur_rtde returns is turned into a typed error by reading the safety state right after it:

- protective stop (safety_status_bits bit 2) -> ``ProtectiveStopError``;
- emergency stop (bit 7)                     -> ``EmergencyStopError``;
- connection dropped or RTDE silent          -> ``ConnectionLostError`` (driver killed);
- anything else (script stopped, refused)    -> ``ControlScriptError``.

Motion is never retried. After a protective stop the arm stays locked until
``unlock_protective_stop()`` (dashboard ``unlock protective stop``, then the control script is
uploaded again). Connecting is retried ``connect_retries`` times only when the controller
refuses the TCP connection (e.g. it is still booting); a script that never starts is not.

Example::

    cfg = URRTDERobotConfig(host="192.168.1.10")
    with URRTDERobot(cfg) as robot:
        robot.move_joints(cfg.home_q, speed=0.5)
"""

from __future__ import annotations

import contextlib
import os
import socket
import subprocess
import sys
import time
import weakref
from pathlib import Path
from typing import Any

import numpy as np

from app.planning.toolpath import Toolpath
from app.robots.config import URRTDERobotConfig
from app.robots.errors import (
    ConnectionLostError,
    ControlScriptError,
    DeviceNotConnectedError,
    EmergencyStopError,
    ProtectiveStopError,
)
from app.robots.robot import Robot, RobotState, SafetyState
from app.robots.ur5e import JOINT_LIMITS_RAD, UR5eKinematics
from app.robots.ur_dashboard import DashboardClient
from app.robots.ur_rtde_driver import Channel
from app.robots.validation import ValidationReport

RTDE_PORT = 30004
# ur_rtde waits 5 s for its control script to report running; our deadline for connect()
# is that plus the process start and the RTDE handshake.
# ur_rtde gives its control script 5 s to report running (then RuntimeError). Our own deadline
# for connect() sits just above that, so "never starts" is an error within 6 s even when the
# machine is loaded and ur_rtde's answer is late.
CONNECT_DEADLINE_S = 5.8
CALL_DEADLINE_S = 5.0
SAFETY_BIT_PROTECTIVE = 2
# After a False, how long to wait for the safety state to explain it (the receive stream may
# lag the control stream by a package or two).
EXPLAIN_FALSE_S = 0.1
SAFETY_BIT_EMERGENCY = 7
# After a move returns, the receive stream may still hold packets from before its end (seen:
# q 0.192 read after a blocking 0.2 rad moveJ at 1 rad/s); state() waits at most this long
# for two fresh packets that agree, i.e. the robot at rest where the move ended.
SETTLE_S = 0.2


class URRTDERobot(Robot):
    """A UR controller reached over RTDE."""

    def __init__(self, config: URRTDERobotConfig) -> None:
        super().__init__(
            UR5eKinematics(
                tcp_offset=config.tcp_offset, joint_limits=tuple(JOINT_LIMITS_RAD.tolist())
            ),
            config.limits,
        )
        self.config = config
        self.name = f"UR controller at {config.host}"
        self._proc: Any = None
        self._pipe: Any = None
        # A driver started now (interpreter + ur_rtde imported) so connect() does not wait
        # for it; finalize() ends it if this object is dropped without connecting.
        self._warm: tuple[Any, Channel] | None = None
        if config.prestart_driver:
            self._warm = _spawn_driver()
            weakref.finalize(self, _end_process, self._warm[0])
        self._dashboard = DashboardClient(
            config.host, config.dashboard_port, config.dashboard_timeout_s
        )
        self._moving = False
        self.connect_times_s: dict[str, float] = {}
        # Every motion command handed to ur_rtde, with its time (for tests and the run record).
        self.sent: list[tuple[str, float]] = []

    # ------------------------------------------------------------- lifecycle
    @property
    def is_connected(self) -> bool:
        return self._proc is not None and self._proc.poll() is None

    def connect(self) -> None:
        if self.is_connected:
            return
        attempts = self.config.connect_retries + 1
        for attempt in range(attempts):
            try:
                self._connect_once()
                return
            except ConnectionLostError:
                if attempt + 1 >= attempts:
                    raise
                time.sleep(self.config.retry_delay_s)

    def _probe(self) -> None:
        """Fail at once, without starting the driver, when nothing listens on the RTDE port."""
        host = self.config.host
        try:
            with socket.create_connection(
                (host, RTDE_PORT), timeout=self.config.dashboard_timeout_s
            ):
                pass
        except OSError as exc:
            reason = exc.strerror or type(exc).__name__
            raise ConnectionLostError(
                f"no UR controller at {host}:{RTDE_PORT} ({reason})"
            ) from None

    def _connect_once(self) -> None:
        t0 = time.perf_counter()
        self._probe()
        self._start_driver()
        host = self.config.host
        try:
            left = CONNECT_DEADLINE_S - (time.perf_counter() - t0)
            times = self._call("connect", left, host=host, frequency=self.config.rtde_frequency_hz)
        except _DriverError as exc:
            self._kill_driver()
            if "Could not connect" in exc.message or "Connection refused" in exc.message:
                raise ConnectionLostError(
                    f"no UR controller at {host}:{RTDE_PORT} (ur_rtde: {exc.message})"
                ) from None
            if "control script" in exc.message.lower():
                raise ControlScriptError(
                    f"control script never started on {host} (ur_rtde: {exc.message})"
                ) from None
            raise ConnectionLostError(
                f"could not connect to the UR controller at {host} (ur_rtde: {exc.message})"
            ) from None
        except _DeadlineError:
            self._kill_driver()
            raise ControlScriptError(
                f"control script never started on {host} "
                f"(ur_rtde: no answer within {CONNECT_DEADLINE_S:.1f} s)"
            ) from None
        self.connect_times_s = {**times, "total_s": time.perf_counter() - t0}
        with contextlib.suppress(ConnectionLostError):
            self._dashboard.connect()
        self._check(
            self._call("set_tcp", CALL_DEADLINE_S, offset=list(self.config.tcp_offset)), "setTcp"
        )
        self._check(
            self._call(
                "set_payload",
                CALL_DEADLINE_S,
                mass=self.config.payload_kg,
                cog=list(self.config.payload_cog_m),
            ),
            "setPayload",
        )

    def reconnect(self) -> None:
        """Operator action after a ConnectionLostError: a fresh driver and connection (with the
        configured bounded retries). Nothing that was interrupted is resent."""
        self.disconnect()
        self.connect()

    def disconnect(self) -> None:
        if self._proc is None:
            return
        try:
            if self._proc.poll() is None:
                self._call("disconnect", CALL_DEADLINE_S)
                self._pipe.send(["exit", {}])
                self._proc.wait(timeout=2.0)
        except (
            _DeadlineError,
            _DriverError,
            ConnectionLostError,
            OSError,
            subprocess.TimeoutExpired,
        ):
            pass
        finally:
            self._kill_driver()
            self._dashboard.close()

    # ---------------------------------------------------------- driver plumbing
    def _start_driver(self) -> None:
        warm, self._warm = self._warm, None
        if warm is not None and warm[0].poll() is None:
            self._proc, self._pipe = warm
            return
        if warm is not None:
            warm[1].close()
        self._proc, self._pipe = _spawn_driver()

    def _kill_driver(self) -> None:
        """End the driver, and with it any reconnect-and-resend ur_rtde might attempt."""
        if self._proc is not None:
            if self._proc.poll() is None:
                self._proc.kill()
            with contextlib.suppress(subprocess.TimeoutExpired):
                self._proc.wait(timeout=2.0)
        if self._pipe is not None:
            self._pipe.close()
        self._proc = self._pipe = None
        self._moving = False

    def _call(self, method: str, deadline_s: float, **kwargs: Any) -> Any:
        if self._proc is None:
            raise DeviceNotConnectedError(f"{self.name} is not connected. Run .connect() first.")
        try:
            self._pipe.send([method, kwargs])
        except OSError:
            self._kill_driver()
            raise ConnectionLostError(f"{self.name}: driver process is gone") from None
        end = time.monotonic() + deadline_s
        while True:
            left = end - time.monotonic()
            if left <= 0:
                raise _DeadlineError(method)
            try:
                ready = self._pipe.poll(min(left, 0.05))
            except EOFError:
                ready = False
            if not ready:
                if self._proc.poll() is not None:
                    self._kill_driver()
                    raise ConnectionLostError(f"{self.name}: driver process ended during {method}")
                continue
            try:
                msg = self._pipe.recv()
            except EOFError:
                self._kill_driver()
                raise ConnectionLostError(
                    f"{self.name}: driver process ended during {method}"
                ) from None
            if msg[0] == "ok":
                return msg[1]
            if msg[0] == "error":
                raise _DriverError(msg[1], msg[2])
            if msg[0] == "event" and msg[1] == "connection_lost":
                self._kill_driver()
                raise ConnectionLostError(
                    f"{self.name}: connection lost during {method} ({msg[2]}); motion not retried"
                )

    def _check(self, ok: bool, what: str) -> None:
        if not ok:
            self._raise_for_false(what)

    def _raise_for_false(self, what: str) -> None:
        """ur_rtde said False: find out why from the safety state and raise the typed error."""
        deadline = time.monotonic() + EXPLAIN_FALSE_S
        while True:
            try:
                st = self._call("state", CALL_DEADLINE_S)
            except (_DeadlineError, _DriverError) as exc:
                self._kill_driver()
                raise ConnectionLostError(
                    f"{self.name}: {what} failed and the state cannot be read ({exc})"
                ) from None
            bits = int(st["safety_status_bits"])
            explained = st["emergency_stop"] or st["protective_stop"] or not st["connected"]
            if explained or bits & ((1 << SAFETY_BIT_EMERGENCY) | (1 << SAFETY_BIT_PROTECTIVE)):
                break
            if time.monotonic() > deadline:
                break
            time.sleep(0.01)
        if st["emergency_stop"] or bits & (1 << SAFETY_BIT_EMERGENCY):
            raise EmergencyStopError(
                f"{self.name}: emergency stop during {what}; release it on the cell, then reconnect"
            )
        if st["protective_stop"] or bits & (1 << SAFETY_BIT_PROTECTIVE):
            raise ProtectiveStopError(
                f"{self.name}: protective stop during {what}; check the cell, then call unlock_protective_stop()"
            )
        if not st["connected"]:
            self._kill_driver()
            raise ConnectionLostError(
                f"{self.name}: connection lost during {what}; motion not retried"
            )
        running = "running" if st["program_running"] else "not running"
        raise ControlScriptError(
            f"{self.name}: {what} refused by the controller (control script {running})"
        )

    def _motion(self, method: str, deadline_s: float, **kwargs: Any) -> None:
        self._moving = True
        self.sent.append((method, time.monotonic()))
        try:
            ok = self._call(method, deadline_s, **kwargs)
        except _DeadlineError:
            self._kill_driver()
            raise ConnectionLostError(
                f"{self.name}: {method} did not finish within {deadline_s:.1f} s; driver stopped, motion not retried"
            ) from None
        except _DriverError as exc:
            self._kill_driver()
            raise ConnectionLostError(
                f"{self.name}: {method} failed (ur_rtde: {exc.message})"
            ) from None
        finally:
            self._moving = False
        self._check(ok, method)
        self._settle()

    def _settle(self) -> None:
        """Read state until two packets newer than the one at hand show the same joints (or
        ``SETTLE_S`` passes), so that what a caller reads after a move is where it ended."""
        deadline = time.monotonic() + SETTLE_S
        last = self._state()
        fresh = 0
        while time.monotonic() < deadline:
            time.sleep(0.002)
            st = self._state()
            if st.time_s == last.time_s:
                continue
            fresh += 1
            if fresh >= 2 and np.array_equal(st.q, last.q):
                return
            last = st

    @staticmethod
    def _deadline(report: ValidationReport) -> float:
        # The planned duration plus room for ur_rtde's script re-upload and the controller's
        # own acceleration phases; past this something is wrong and we stop waiting.
        return 2.0 * report.estimated_duration_s + 5.0

    # ----------------------------------------------------------------- state
    def _state(self) -> RobotState:
        try:
            st = self._call("state", CALL_DEADLINE_S)
        except (_DeadlineError, _DriverError) as exc:
            self._kill_driver()
            raise ConnectionLostError(f"{self.name}: state cannot be read ({exc})") from None
        q = np.asarray(st["q"], dtype=np.float64)
        bits = int(st["safety_status_bits"])
        if st["emergency_stop"] or bits & (1 << SAFETY_BIT_EMERGENCY):
            safety = SafetyState.EMERGENCY_STOP
        elif st["protective_stop"] or bits & (1 << SAFETY_BIT_PROTECTIVE):
            safety = SafetyState.PROTECTIVE_STOP
        else:
            safety = SafetyState.NORMAL
        return RobotState(
            q=q,
            tcp_pose=np.asarray(st["tcp_pose"], dtype=np.float64),
            base_from_flange=self.kinematics.fk_flange(q),
            safety=safety,
            program_running=bool(st["program_running"]),
            time_s=float(st["timestamp"]),
        )

    # ---------------------------------------------------------------- motion
    def _move_joints(self, q: np.ndarray, speed: float, accel: float) -> None:
        span = float(np.max(np.abs(q - self.state().q)))
        self._motion(
            "move_j",
            2.0 * (span / speed + speed / accel) + 5.0,
            q=q.tolist(),
            speed=speed,
            accel=accel,
        )

    def _move_linear(
        self, pose: np.ndarray, speed: float, accel: float, report: ValidationReport
    ) -> None:
        self._motion("move_l", self._deadline(report), pose=pose.tolist(), speed=speed, accel=accel)

    def _move_path(self, toolpath: Toolpath, report: ValidationReport) -> None:
        rows = path_rows(toolpath)
        self._motion("move_path", self._deadline(report), rows=rows)

    def _stop(self, decel: float) -> None:
        if self._moving:
            # A call is in flight in the driver: stop the program from the dashboard, which
            # ends the motion; the waiting call then returns False.
            self._dashboard.stop_program()
            return
        with contextlib.suppress(_DriverError):
            self._call("stop_l", CALL_DEADLINE_S, accel=decel)

    def _unlock_protective_stop(self) -> None:
        answer = self._dashboard.unlock_protective_stop()
        deadline = time.monotonic() + 3.0
        while self.state().safety is SafetyState.PROTECTIVE_STOP:
            if time.monotonic() > deadline:
                raise ProtectiveStopError(
                    f"{self.name}: protective stop not released (dashboard: {answer!r})"
                )
            time.sleep(0.02)
        if not self._call("reupload", CALL_DEADLINE_S + 1.0, timeout_s=CALL_DEADLINE_S):
            raise ControlScriptError(
                f"{self.name}: control script did not restart after the protective stop"
            )


def _spawn_driver() -> tuple[subprocess.Popen[bytes], Channel]:
    """Start ``python -m app.robots.ur_rtde_driver`` with a JSON-lines channel on two pipes."""
    to_child_r, to_child_w = os.pipe()
    from_child_r, from_child_w = os.pipe()
    repo_root = str(Path(__file__).resolve().parents[2])
    env = dict(os.environ)
    env["PYTHONPATH"] = repo_root + (
        os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else ""
    )
    try:
        proc = subprocess.Popen(
            [sys.executable, "-m", "app.robots.ur_rtde_driver", str(to_child_r), str(from_child_w)],
            pass_fds=(to_child_r, from_child_w),
            stdin=subprocess.DEVNULL,
            env=env,
            cwd=repo_root,
        )
    finally:
        os.close(to_child_r)
        os.close(from_child_w)
    return proc, Channel(from_child_r, to_child_w)


def _end_process(proc: subprocess.Popen[bytes]) -> None:
    if proc.poll() is None:
        proc.kill()
        with contextlib.suppress(subprocess.TimeoutExpired):
            proc.wait(timeout=2.0)


def path_rows(toolpath: Toolpath) -> list[list[float]]:
    """ur_rtde moveL(path) rows ``[x, y, z, rx, ry, rz, v, a, r]``."""
    rows = np.column_stack(
        [toolpath.poses, toolpath.speeds, toolpath.accelerations, toolpath.blend_radii]
    )
    return [[float(x) for x in row] for row in rows]


class _DeadlineError(Exception):
    pass


class _DriverError(Exception):
    def __init__(self, kind: str, message: str) -> None:
        super().__init__(f"{kind}: {message}")
        self.kind, self.message = kind, message
