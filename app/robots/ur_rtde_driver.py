"""The process that owns ur_rtde's interfaces; ``ur_rtde_backend.URRTDERobot`` talks to it.

Why a separate process rather than calling ur_rtde in the station's own:

- ur_rtde's pybind constructors hold the GIL while they wait for the controller, so a timeout
  in the calling process cannot even run;
- on a lost connection ur_rtde 1.6.5's ``sendCommand`` reconnects by itself and sends the same
  command again (``reconnect(); return sendCommand(cmd)`` in rtde_control_interface.cpp), and a
  call can block for ever. A motion must never be repeated without an operator, so on a lost
  connection or a missed deadline the backend kills this process: that ends any hidden retry.

It is started as ``python -m app.robots.ur_rtde_driver RFD WFD`` (a plain subprocess, not
multiprocessing's spawn, which would re-import the station's main module and cost ~0.5 s) and
speaks JSON lines over two inherited pipes, not stdout, because ur_rtde's C++ code prints there.
The parent sends ``[method, kwargs]``; the child answers ``["ok", value]`` or
``["error", exception type name, message, traceback]``. While a call runs, a monitor thread
watches the receive interface and sends ``["event", "connection_lost", detail]`` once.
"""

from __future__ import annotations

import contextlib
import json
import os
import select
import sys
import threading
import time
import traceback
from typing import Any

STALE_AFTER_S = 0.5


class Channel:
    """JSON lines over a pair of file descriptors, with a poll that honours a timeout."""

    def __init__(self, read_fd: int, write_fd: int) -> None:
        self.read_fd, self.write_fd = read_fd, write_fd
        self._buf = b""

    def send(self, obj: Any) -> None:
        data = (json.dumps(obj) + "\n").encode()
        view = memoryview(data)
        while view:
            n = os.write(self.write_fd, view)
            view = view[n:]

    def poll(self, timeout: float) -> bool:
        if b"\n" in self._buf:
            return True
        ready, _, _ = select.select([self.read_fd], [], [], max(timeout, 0.0))
        if not ready:
            return False
        chunk = os.read(self.read_fd, 1 << 16)
        if not chunk:
            raise EOFError("channel closed")
        self._buf += chunk
        return b"\n" in self._buf

    def recv(self) -> Any:
        while b"\n" not in self._buf:
            self.poll(1.0)
        line, self._buf = self._buf.split(b"\n", 1)
        return json.loads(line)

    def close(self) -> None:
        for fd in (self.read_fd, self.write_fd):
            with contextlib.suppress(OSError):
                os.close(fd)


class _Driver:
    def __init__(self, pipe: Any) -> None:
        self.pipe = pipe
        self.send_lock = threading.Lock()
        self.rtde_c: Any = None
        self.rtde_r: Any = None
        self.busy = threading.Event()
        self.lost_reported = False

    def send(self, msg: list[Any]) -> None:
        with self.send_lock:
            self.pipe.send(msg)

    # ---------------------------------------------------------------- methods
    def connect(self, host: str, frequency: float) -> dict[str, float]:
        import rtde_control
        import rtde_receive

        t0 = time.perf_counter()
        self.rtde_r = rtde_receive.RTDEReceiveInterface(host, frequency)
        t1 = time.perf_counter()
        self.rtde_c = rtde_control.RTDEControlInterface(host, frequency)
        t2 = time.perf_counter()
        return {"receive_s": t1 - t0, "control_s": t2 - t1}

    def state(self) -> dict[str, Any]:
        r, c = self.rtde_r, self.rtde_c
        return {
            "q": list(r.getActualQ()),
            "tcp_pose": list(r.getActualTCPPose()),
            "safety_status_bits": int(r.getSafetyStatusBits()),
            # The receive stream may be a package behind the control stream that made a call
            # return False; the backend polls this briefly (EXPLAIN_FALSE_S).
            "protective_stop": bool(r.isProtectiveStopped()),
            "emergency_stop": bool(r.isEmergencyStopped()),
            "runtime_state": int(r.getRuntimeState()),
            "robot_status": int(r.getRobotStatus()),
            "program_running": bool(c.isProgramRunning()) if c is not None else False,
            "connected": bool(r.isConnected()) and (c is None or bool(c.isConnected())),
            "timestamp": float(r.getTimestamp()),
        }

    def set_tcp(self, offset: list[float]) -> bool:
        return bool(self.rtde_c.setTcp(offset))

    def set_payload(self, mass: float, cog: list[float]) -> bool:
        return bool(self.rtde_c.setPayload(mass, cog))

    def move_j(self, q: list[float], speed: float, accel: float) -> bool:
        return bool(self.rtde_c.moveJ(q, speed, accel))

    def move_l(self, pose: list[float], speed: float, accel: float) -> bool:
        return bool(self.rtde_c.moveL(pose, speed, accel))

    def move_path(self, rows: list[list[float]]) -> bool:
        return bool(self.rtde_c.moveL(rows))

    def stop_l(self, accel: float) -> bool:
        self.rtde_c.stopL(accel)
        return True

    def stop_j(self, accel: float) -> bool:
        self.rtde_c.stopJ(accel)
        return True

    def reupload(self, timeout_s: float) -> bool:
        """Upload the control script again (after a protective stop) and wait until it runs."""
        self.rtde_c.reuploadScript()
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if self.rtde_c.isProgramRunning():
                return True
            time.sleep(0.01)
        return False

    def disconnect(self) -> bool:
        if self.rtde_c is not None:
            try:
                self.rtde_c.stopScript()
            finally:
                self.rtde_c.disconnect()
        if self.rtde_r is not None:
            self.rtde_r.disconnect()
        self.rtde_c = self.rtde_r = None
        return True

    # ---------------------------------------------------------------- monitor
    def monitor(self) -> None:
        """While a call runs: report a dropped or silent receive connection once."""
        last_ts, last_change = None, time.monotonic()
        while True:
            time.sleep(0.02)
            if not self.busy.is_set() or self.rtde_r is None or self.lost_reported:
                last_ts, last_change = None, time.monotonic()
                continue
            try:
                connected = bool(self.rtde_r.isConnected())
                ts = float(self.rtde_r.getTimestamp())
            except Exception as exc:
                connected, ts = False, None
                detail = f"receive interface failed: {exc}"
            else:
                detail = "receive interface disconnected"
            now = time.monotonic()
            if ts is not None and ts != last_ts:
                last_ts, last_change = ts, now
            stale = now - last_change > STALE_AFTER_S
            if not connected or stale:
                if stale and connected:
                    detail = f"no RTDE data for {now - last_change:.2f} s"
                self.lost_reported = True
                self.send(["event", "connection_lost", detail])

    def serve(self) -> None:
        threading.Thread(target=self.monitor, daemon=True).start()
        while True:
            try:
                method, kwargs = self.pipe.recv()
            except (EOFError, OSError, ValueError):
                return
            if method == "exit":
                self.send(["ok", None])
                return
            self.busy.set()
            try:
                value = getattr(self, method)(**kwargs)
            except Exception as exc:
                first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
                self.send(["error", type(exc).__name__, first, traceback.format_exc(limit=3)])
            else:
                self.send(["ok", value])
            finally:
                self.busy.clear()


def main(argv: list[str]) -> int:
    """Child-process entry point: ``python -m app.robots.ur_rtde_driver READ_FD WRITE_FD``."""
    channel = Channel(int(argv[0]), int(argv[1]))
    # Import ur_rtde now: a driver is started ahead of connect() (prestart_driver), and this
    # is most of its start-up time.
    import rtde_control  # noqa: F401
    import rtde_receive  # noqa: F401

    _Driver(channel).serve()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
