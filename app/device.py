"""What every device (camera, robot, tool) shares: connect, disconnect, and ``with device:``."""

from __future__ import annotations

import abc
from types import TracebackType
from typing import Self


class Connectable(abc.ABC):
    """A device that is connected before use and disconnected after, also on an error."""

    @abc.abstractmethod
    def connect(self) -> None: ...

    @abc.abstractmethod
    def disconnect(self) -> None: ...

    def __enter__(self) -> Self:
        self.connect()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.disconnect()
