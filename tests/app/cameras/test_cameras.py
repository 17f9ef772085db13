from __future__ import annotations

import numpy as np
import pytest

from app.cameras.camera import (
    Camera,
    CameraNotConnectedError,
    CaptureTimeoutError,
    CorruptFrameError,
    Frame,
)
from app.cameras.replay import ReplayCamera
from app.errors import DeviceError, InputError
from app.io_utils import write_image
from calibration.camera import CameraModel

MODEL = CameraModel(width=64, height=48, camera_matrix=[[50, 0, 32], [0, 50, 24], [0, 0, 1]])


def test_replay_returns_images_in_order_then_stops(tmp_path) -> None:
    for i in range(3):
        write_image(tmp_path / f"{i:02d}.png", np.full((48, 64, 3), i * 10, np.uint8))
    with ReplayCamera(MODEL, tmp_path) as cam:
        values = [int(cam.capture().image[0, 0, 0]) for _ in range(3)]
        with pytest.raises(DeviceError, match="exhausted"):
            cam.capture()
    assert values == [0, 10, 20]


def test_replay_rejects_wrong_size_and_corrupt_files(tmp_path) -> None:
    write_image(tmp_path / "00.png", np.zeros((10, 10, 3), np.uint8))
    (tmp_path / "01.png").write_bytes(b"not a png")
    with ReplayCamera(MODEL, tmp_path) as cam:
        with pytest.raises(CorruptFrameError, match="10x10"):
            cam.capture()
        with pytest.raises(CorruptFrameError, match="could not decode"):
            cam.capture()


def test_replay_missing_folder_is_input_error(tmp_path) -> None:
    with pytest.raises(InputError, match="not found"):
        ReplayCamera(MODEL, tmp_path / "nope").connect()


def test_capture_requires_connect() -> None:
    with pytest.raises(CameraNotConnectedError, match=r"Run \.connect\(\) first"):
        ReplayCamera(MODEL, ".").capture()


class _SlowCamera(Camera):
    def _connect(self) -> None:
        pass

    def _grab(self) -> Frame:
        import time

        time.sleep(0.05)
        return Frame(np.zeros((48, 64, 3), np.uint8), 0.0, "slow")


def test_slow_capture_is_a_timeout_not_a_hang() -> None:
    with _SlowCamera(MODEL, timeout_s=0.01) as cam, pytest.raises(CaptureTimeoutError):
        cam.capture()


def test_opencv_camera_with_absent_device_fails_clearly() -> None:
    from app.cameras.opencv_camera import OpenCVCamera

    with pytest.raises(DeviceError, match="cannot open"):
        OpenCVCamera(MODEL, "/dev/no-such-camera").connect()


def test_capture_mean_averages_frames_in_a_row(tmp_path) -> None:
    for i, level in enumerate((10, 20, 61, 99)):
        write_image(tmp_path / f"{i:02d}.png", np.full((48, 64, 3), level, np.uint8))
    with ReplayCamera(MODEL, tmp_path) as cam:
        assert int(cam.capture_mean(3).image[0, 0, 0]) == 30  # 91 / 3 rounded
        assert int(cam.capture_mean(1).image[0, 0, 0]) == 99


def test_sim_burst_is_one_exposure_with_less_noise() -> None:
    """The sim's burst is one rendering whose sensor noise is drawn per frame (exposure,
    white balance and focus drawn once, as a real burst shares them): 4 frames carry about
    half a single frame's noise, measured against a 32-frame mean of the same draw."""
    from app.cameras.sim import SimCamera
    from datasets.synthetic.cameras import wrist_camera
    from datasets.synthetic.render import render
    from datasets.synthetic.wrist_set import wrist_sample

    scene, _rendered, rec = wrist_sample(5, 0)
    pose = np.asarray(rec["base_from_camera"])
    camera = wrist_camera()

    def shot(frames: int) -> np.ndarray:
        img = render(scene, camera, pose, rng=np.random.default_rng(11), frames=frames).image
        return img.astype(np.float32)

    one, four, ref = shot(1), shot(4), shot(32)
    ratio = float(np.std(four - ref) / np.std(one - ref))
    assert 0.35 < ratio < 0.65, ratio
    with SimCamera(camera, lambda: scene, lambda: pose) as cam:
        cam.reseed(11)
        burst = cam.capture_mean(4).image
        cam.reseed(11)
        single = cam.capture().image  # the burst does not stick
    np.testing.assert_array_equal(burst, four.astype(np.uint8))
    np.testing.assert_array_equal(single, one.astype(np.uint8))
