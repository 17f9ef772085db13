"""Fixtures for the ur_rtde backend tests: one emulator at a time (its ports are fixed)."""

from __future__ import annotations

import contextlib
import fcntl
import os
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

LOCK_PATH = Path(tempfile.gettempdir()) / "seampath_ur_emulator.lock"


@contextlib.contextmanager
def emulator_lock(wait_s: float = 60.0) -> Iterator[None]:
    """Exclusive across processes: ur_rtde only talks to 30004/29999/30003 on the host."""
    fd = os.open(LOCK_PATH, os.O_CREAT | os.O_RDWR, 0o666)
    deadline = time.monotonic() + wait_s
    try:
        while True:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                if time.monotonic() > deadline:
                    pytest.skip("another UR emulator run holds the lock")
                time.sleep(0.2)
        yield
    finally:
        with contextlib.suppress(OSError):
            fcntl.flock(fd, fcntl.LOCK_UN)
        os.close(fd)


@pytest.fixture(scope="module")
def emulator_slot() -> Iterator[None]:
    pytest.importorskip("rtde_control")
    from tests.support.ur_emulator import ports_free

    with emulator_lock():
        if not ports_free():
            pytest.skip("UR controller ports 30004/29999/30003 on 127.0.0.1 are busy")
        yield


@pytest.fixture(scope="module")
def emulator(emulator_slot: None) -> Iterator[object]:
    from tests.support.ur_emulator import EmulatorProcess, PortsBusyError

    try:
        emu = EmulatorProcess(time_scale=2.0).start()
    except PortsBusyError as exc:
        pytest.skip(str(exc))
    try:
        yield emu
    finally:
        emu.stop()
