"""A minimal client for the UR dashboard server (TCP 29999, one text line per command).

Written here because the ur_rtde 1.6.5 wheel does not expose its ``DashboardClient`` to Python
(only rtde_control, rtde_receive and rtde_io are bound). The protocol is UR's documented one:
the server greets with one line, then answers each ``command\\n`` with one line.

Used for operator actions and state that RTDE does not carry: ``unlock protective stop``,
``close safety popup``, ``safetystatus``, ``robotmode``, and ``stop`` (stops the running
program, which brings a moving arm to a controlled stop).
"""

from __future__ import annotations

import socket

from app.robots.errors import ConnectionLostError


class DashboardClient:
    def __init__(self, host: str, port: int = 29999, timeout_s: float = 2.0) -> None:
        self.host, self.port, self.timeout_s = host, port, timeout_s
        self._sock: socket.socket | None = None
        self._buf = b""

    @property
    def is_connected(self) -> bool:
        return self._sock is not None

    def connect(self) -> str:
        """Connect and return the greeting line."""
        try:
            self._sock = socket.create_connection((self.host, self.port), timeout=self.timeout_s)
        except OSError as exc:
            raise ConnectionLostError(
                f"no UR dashboard server at {self.host}:{self.port} ({exc.strerror or exc})"
            ) from None
        return self._read_line()

    def close(self) -> None:
        if self._sock is not None:
            try:
                self._sock.close()
            finally:
                self._sock = None
                self._buf = b""

    def send(self, command: str) -> str:
        """Send one command, return the answer line (without the newline)."""
        if self._sock is None:
            self.connect()
        assert self._sock is not None
        try:
            self._sock.sendall(command.encode() + b"\n")
        except OSError as exc:
            self.close()
            raise ConnectionLostError(
                f"dashboard {self.host}:{self.port}: send failed ({exc})"
            ) from None
        return self._read_line()

    def _read_line(self) -> str:
        assert self._sock is not None
        try:
            while b"\n" not in self._buf:
                chunk = self._sock.recv(4096)
                if not chunk:
                    raise ConnectionLostError(
                        f"dashboard {self.host}:{self.port} closed the connection"
                    )
                self._buf += chunk
        except TimeoutError:
            self.close()
            raise ConnectionLostError(
                f"dashboard {self.host}:{self.port}: no answer within {self.timeout_s} s"
            ) from None
        except OSError as exc:
            self.close()
            raise ConnectionLostError(f"dashboard {self.host}:{self.port}: {exc}") from None
        line, self._buf = self._buf.split(b"\n", 1)
        return line.decode(errors="replace").strip()

    # Operator and state commands -------------------------------------------------------
    def unlock_protective_stop(self) -> str:
        self.send("close safety popup")
        return self.send("unlock protective stop")

    def safety_status(self) -> str:
        """E.g. ``NORMAL``, ``PROTECTIVE_STOP``, ``ROBOT_EMERGENCY_STOP``."""
        answer = self.send("safetystatus")
        return answer.split(":", 1)[-1].strip()

    def robot_mode(self) -> str:
        return self.send("robotmode").split(":", 1)[-1].strip()

    def stop_program(self) -> str:
        return self.send("stop")
