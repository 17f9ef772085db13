"""Errors every layer raises for outcomes the CLI maps to exit codes.

This module imports nothing, so any package (calibration, models, datasets, planning) may use it
without pulling in the station application.
"""

from __future__ import annotations


class InputError(ValueError):
    """Bad input: a file, field or argument that is not what was expected (exit code 2).

    The message is one line naming the file or field, what was expected and what came.
    """


class NothingFoundError(Exception):
    """A valid input in which the thing looked for is not there (exit code 3)."""


class SafetyError(RuntimeError):
    """A path or command that would break a limit; nothing was sent to the robot."""


class DeviceError(RuntimeError):
    """A robot, camera or tool that failed, stopped or does not answer."""


def where(path: object, field: str | None = None) -> str:
    """Format ``file`` or ``file: field`` for error messages."""
    return f"{path}: {field}" if field else f"{path}"
