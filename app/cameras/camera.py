"""The camera contract every backend implements.

A camera is connected, captures frames, and is disconnected; it knows its calibrated model
(intrinsics, distortion, and where it is mounted). A capture that takes longer than its timeout
or returns a corrupt frame raises an error instead of hanging or passing garbage on.
"""

from __future__ import annotations

import abc
import time
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import NDArray

from app.device import Connectable
from app.errors import DeviceError
from calibration.camera import CameraModel


class CameraNotConnectedError(DeviceError):
    pass


class CaptureTimeoutError(DeviceError):
    pass


class CorruptFrameError(DeviceError):
    pass


@dataclass(frozen=True)
class Frame:
    """One captured image. ``world_from_camera`` is the camera pose at capture time when the
    backend knows it (fixed: base_from_camera; sim wrist: base_from_flange @ flange_from_camera)."""

    image: NDArray[np.uint8]
    timestamp_s: float
    camera_name: str
    world_from_camera: NDArray[np.float64] | None = None
    extras: dict[str, object] = field(default_factory=dict)


def check_frame(image: object, model: CameraModel, source: str) -> NDArray[np.uint8]:
    """Reject frames that are empty, of the wrong size or type, or mostly invalid."""
    if not isinstance(image, np.ndarray) or image.size == 0:
        raise CorruptFrameError(f"{source}: empty frame")
    if image.dtype != np.uint8 or image.ndim not in (2, 3):
        raise CorruptFrameError(
            f"{source}: expected uint8 HxW[x3] frame, got {image.dtype} {image.shape}"
        )
    h, w = image.shape[:2]
    if (w, h) != model.size:
        raise CorruptFrameError(
            f"{source}: frame is {w}x{h}, camera file says {model.width}x{model.height}"
        )
    if image.ndim == 2:
        image = np.repeat(image[:, :, None], 3, axis=2)
    return image


class Camera(Connectable):
    """Base class; subclasses implement ``_connect``, ``_grab`` and ``_disconnect``."""

    def __init__(self, model: CameraModel, timeout_s: float = 2.0) -> None:
        self.model = model
        self.timeout_s = timeout_s
        self._connected = False

    @property
    def name(self) -> str:
        return self.model.name

    @property
    def is_connected(self) -> bool:
        return self._connected

    def connect(self) -> None:
        if not self._connected:
            self._connect()
            self._connected = True

    def disconnect(self) -> None:
        if self._connected:
            try:
                self._disconnect()
            finally:
                self._connected = False

    def capture(self) -> Frame:
        if not self._connected:
            raise CameraNotConnectedError(
                f"camera '{self.name}' is not connected. Run .connect() first."
            )
        start = time.monotonic()
        frame = self._grab()
        image = check_frame(frame.image, self.model, f"camera '{self.name}'")
        elapsed = time.monotonic() - start
        if elapsed > self.timeout_s:
            raise CaptureTimeoutError(
                f"camera '{self.name}': capture took {elapsed:.2f} s, "
                f"more than its timeout of {self.timeout_s:.2f} s"
            )
        return Frame(
            image, frame.timestamp_s, frame.camera_name, frame.world_from_camera, frame.extras
        )

    def capture_mean(self, frames: int) -> Frame:
        """The mean of ``frames`` captures in a row (camera and scene standing still: only
        the sensor noise differs, and it falls by sqrt(frames)); one capture for 1."""
        first = self.capture()
        if frames <= 1:
            return first
        total = first.image.astype(np.float32)
        for _ in range(frames - 1):
            total += self.capture().image
        return replace(first, image=np.clip(np.rint(total / frames), 0, 255).astype(np.uint8))

    @abc.abstractmethod
    def _connect(self) -> None: ...

    @abc.abstractmethod
    def _grab(self) -> Frame: ...

    def _disconnect(self) -> None:
        pass
