"""UVC / GigE cameras through OpenCV's VideoCapture (index, device path or stream URL)."""

from __future__ import annotations

import threading
import time

import cv2
import numpy as np

from app.cameras.camera import Camera, CaptureTimeoutError, CorruptFrameError, Frame
from app.errors import DeviceError
from calibration.camera import CameraModel


class OpenCVCamera(Camera):
    """``VideoCapture.read`` can block forever on a dead USB or network camera, so each grab
    runs in a worker thread and is abandoned after ``timeout_s``."""

    def __init__(self, model: CameraModel, source: int | str, timeout_s: float = 2.0) -> None:
        super().__init__(model, timeout_s)
        self.source = source
        self._capture: cv2.VideoCapture | None = None

    def _connect(self) -> None:
        capture = cv2.VideoCapture(self.source)
        if not capture.isOpened():
            raise DeviceError(f"camera '{self.name}': cannot open video source {self.source!r}")
        capture.set(cv2.CAP_PROP_FRAME_WIDTH, self.model.width)
        capture.set(cv2.CAP_PROP_FRAME_HEIGHT, self.model.height)
        self._capture = capture

    def _grab(self) -> Frame:
        assert self._capture is not None
        result: list[tuple[bool, np.ndarray | None]] = []
        worker = threading.Thread(target=lambda: result.append(self._capture.read()), daemon=True)
        worker.start()
        worker.join(self.timeout_s)
        if not result:
            raise CaptureTimeoutError(
                f"camera '{self.name}': no frame from {self.source!r} within {self.timeout_s:.1f} s"
            )
        ok, image = result[0]
        if not ok or image is None:
            raise CorruptFrameError(f"camera '{self.name}': read from {self.source!r} failed")
        return Frame(image, time.time(), self.name, self.model.base_from_camera)

    def _disconnect(self) -> None:
        if self._capture is not None:
            self._capture.release()
            self._capture = None
