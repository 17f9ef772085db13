"""Replay a folder of images as a camera: for tests, offline runs and reproducing a cycle."""

from __future__ import annotations

import time
from pathlib import Path

from app.cameras.camera import Camera, CorruptFrameError, Frame
from app.errors import DeviceError, InputError
from app.io_utils import read_image
from calibration.camera import CameraModel

IMAGE_SUFFIXES = {".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff"}


class ReplayCamera(Camera):
    """Frames are the folder's images in name order; ``loop`` starts over at the end."""

    def __init__(self, model: CameraModel, folder: str | Path, loop: bool = False) -> None:
        super().__init__(model, timeout_s=5.0)
        self.folder = Path(folder)
        self.loop = loop
        self._files: list[Path] = []
        self._index = 0

    def _connect(self) -> None:
        if not self.folder.is_dir():
            raise InputError(f"{self.folder}: replay folder not found")
        self._files = sorted(p for p in self.folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
        if not self._files:
            raise InputError(f"{self.folder}: expected image files, found none")
        self._index = 0

    def _grab(self) -> Frame:
        if self._index >= len(self._files):
            if not self.loop:
                raise DeviceError(f"camera '{self.name}': replay of {self.folder} is exhausted")
            self._index = 0
        path = self._files[self._index]
        self._index += 1
        try:
            image = read_image(path)
        except InputError as exc:
            raise CorruptFrameError(str(exc)) from None
        return Frame(
            image, time.time(), self.name, self.model.base_from_camera, {"file": str(path)}
        )
