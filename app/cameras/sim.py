"""The simulated camera: renders the scene model from the camera's current pose.

Fixed camera: the pose is its ``base_from_camera``. Wrist camera: the sim robot's flange pose
times ``flange_from_camera``, read at capture time, so the image shows what the robot sees now.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from app.cameras.camera import Camera, Frame
from calibration.camera import CameraModel

PoseSource = Callable[[], NDArray[np.float64]]


class SimCamera(Camera):
    def __init__(
        self,
        model: CameraModel,
        scene_source: Callable[[], Any],
        pose_source: PoseSource,
        seed: int = 0,
        jpeg_quality: int | None = None,
    ) -> None:
        super().__init__(model, timeout_s=30.0)
        self._scene_source = scene_source
        self._pose_source = pose_source
        self._rng = np.random.default_rng(seed)
        self.jpeg_quality = jpeg_quality
        self.last_extras: dict[str, Any] = {}
        self._frames = 1

    def reseed(self, seed: int | list[int]) -> None:
        """Restart the noise stream (per corner, so runs are reproducible in any order)."""
        self._rng = np.random.default_rng(seed)

    def capture_mean(self, frames: int) -> Frame:
        """One rendering with ``frames`` draws of sensor noise, averaged: the frames of a real
        burst share exposure, white balance and focus (separate captures here each draw their
        own), and the scene is traced once. JPEG, when set, applies to the mean."""
        self._frames = max(1, int(frames))
        try:
            return self.capture()
        finally:
            self._frames = 1

    def _connect(self) -> None:
        pass

    def _grab(self) -> Frame:
        from datasets.synthetic.render import render

        world_from_camera = np.asarray(self._pose_source(), dtype=np.float64)
        rendered = render(
            self._scene_source(), self.model, world_from_camera, rng=self._rng, frames=self._frames
        )
        image = rendered.image
        if self.jpeg_quality is not None:
            ok, buf = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, self.jpeg_quality])
            image = cv2.imdecode(buf, cv2.IMREAD_COLOR) if ok else image
        self.last_extras = {"seam_mask": rendered.seam_mask}
        return Frame(image, time.time(), self.name, world_from_camera, self.last_extras)
