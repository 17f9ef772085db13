"""A fake tool controller on a pty pair, speaking the protocol of app/tools/serial_tool.py.

Test infrastructure only. ``FakeToolDevice()`` opens a pty; ``port`` is the slave's path to give
``SerialToolConfig(port=...)``; a thread answers on the master side. Knobs: ``fault`` (latched
fault text), ``silent`` (never answer), ``corrupt_checksum``, ``spin_up_polls`` (STAT? answers
before the speed is reached), ``checksum`` (answer with ``*HH``).
"""

from __future__ import annotations

import contextlib
import os
import select
import threading
import tty

from app.tools.serial_tool import checksum


class FakeToolDevice:
    def __init__(self, *, checksum: bool = False) -> None:
        self.master, self.slave = os.openpty()
        tty.setraw(self.master)
        tty.setraw(self.slave)
        self.port = os.ttyname(self.slave)
        self.checksum = checksum
        self.enabled = False
        self.speed = 0
        self.set_speed = 0
        self.fault: str | None = None
        self.silent = False
        self.corrupt_checksum = False
        self.spin_up_polls = 0
        self._polls = 0
        self.received: list[str] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2)
        for fd in (self.master, self.slave):
            with contextlib.suppress(OSError):
                os.close(fd)

    def __enter__(self) -> FakeToolDevice:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _reply(self, body: str) -> None:
        if self.silent:
            return
        if self.checksum:
            cs = checksum(body)
            if self.corrupt_checksum:
                cs = f"{(int(cs, 16) ^ 0xFF):02X}"
            body = f"{body}*{cs}"
        os.write(self.master, body.encode() + b"\n")

    def _answer(self, line: str) -> str:
        if "*" in line:
            line, _, _ = line.rpartition("*")
        self.received.append(line)
        if line == "ID?":
            return "ID FAKESPINDLE 1.0"
        if line == "EN 0":
            self.enabled, self.speed = False, 0
            return "OK"
        if line == "CLR":
            self.fault = None
            return "OK"
        if line == "STAT?":
            state = "RUN" if self.enabled else "STOP"
            if self.enabled:
                self._polls += 1
                self.speed = (
                    self.set_speed if self._polls > self.spin_up_polls else self.set_speed // 4
                )
            tail = f"FLT {self.fault}" if self.fault else "OK"
            return f"STAT {state} {self.speed} {tail}"
        if self.fault:
            return f"FLT {self.fault}"
        if line == "EN 1":
            self.enabled, self._polls = True, 0
            return "OK"
        if line.startswith("SPD "):
            try:
                self.set_speed = int(line[4:])
            except ValueError:
                return "ERR bad speed"
            return "OK"
        return f"ERR unknown command {line!r}"

    def _run(self) -> None:
        buf = b""
        while not self._stop.is_set():
            ready, _, _ = select.select([self.master], [], [], 0.05)
            if not ready:
                continue
            try:
                data = os.read(self.master, 1024)
            except OSError:
                return
            buf += data
            while b"\n" in buf:
                raw, buf = buf.split(b"\n", 1)
                self._reply(self._answer(raw.decode(errors="replace").strip()))
