"""The station's two cameras as CameraModel objects, nominal or randomised.

* Fixed overview camera: 1280x1024, f ~ 1450 px, k1 ~ -0.09, about 1 m above the table, looking
  down on ``STATION_TARGET_XY`` with a few degrees of tilt.
* Wrist camera: 640x480, f = 900 px on the flange, optical axis along the flange z axis. From
  0.18-0.32 m above the top face that is 0.2-0.35 mm per pixel.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from calibration.camera import CameraModel
from datasets.synthetic.scene import STATION_TARGET_XY, FrameScene

Array = NDArray[np.float64]

FIXED_SIZE = (1280, 1024)
FIXED_F = 1450.0
FIXED_DIST = (-0.09, 0.03, 0.0004, -0.0003, 0.0)
FIXED_HEIGHT_M = 1.0

WRIST_SIZE = (640, 480)
WRIST_F = 900.0
WRIST_DIST = (-0.04, 0.01, 0.0002, -0.0001, 0.0)
# Camera on the side of the tool, looking along the flange z axis (the tool axis).
WRIST_FLANGE_FROM_CAMERA = np.array(
    [
        [0.0, -1.0, 0.0, 0.0],
        [1.0, 0.0, 0.0, -0.075],
        [0.0, 0.0, 1.0, 0.045],
        [0.0, 0.0, 0.0, 1.0],
    ]
)
WRIST_MM_PER_PX = (0.2, 0.35)
WRIST_DEFAULT_HEIGHT_M = 0.25  # camera above the top face: 0.28 mm/px


def _rotation(axis: Array, angle: float) -> Array:
    from scipy.spatial.transform import Rotation

    out: Array = Rotation.from_rotvec(np.asarray(axis, dtype=np.float64) * angle).as_matrix()
    return out


def looking_down(
    position: Array, yaw: float = 0.0, tilt: float = 0.0, tilt_azimuth: float = 0.0
) -> Array:
    """base_from_camera for a camera at ``position`` whose optical axis points down (-z),
    turned by ``yaw`` about the vertical and then tilted by ``tilt`` toward ``tilt_azimuth``.

    With yaw = 0 the image x axis is base +x and the image y axis is base -y.
    """
    R = np.diag([1.0, -1.0, -1.0])
    R = _rotation(np.array([0.0, 0.0, 1.0]), yaw) @ R
    if tilt:
        axis = np.array([np.sin(tilt_azimuth), -np.cos(tilt_azimuth), 0.0])
        R = _rotation(axis, tilt) @ R
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = position
    return T


def fixed_camera(rng: np.random.Generator | None = None) -> CameraModel:
    """The fixed overview camera with ``base_from_camera`` set; randomised when ``rng`` is given
    (focal length +-3 %, principal point +-20 px, k1 in [-0.11, -0.07], small k2/p1/p2, height
    0.95-1.05 m, tilt 1-6 degrees in any direction, roll +-4 degrees, aim +-30 mm)."""
    w, h = FIXED_SIZE
    if rng is None:
        f = FIXED_F
        fx = fy = f
        cx, cy = (w - 1) / 2, (h - 1) / 2
        dist = np.array(FIXED_DIST)
        height = FIXED_HEIGHT_M
        tilt, az, yaw = np.deg2rad(3.0), np.deg2rad(30.0), 0.0
        aim = np.array([*STATION_TARGET_XY, 0.0])
    else:
        f = FIXED_F * rng.uniform(0.97, 1.03)
        fx, fy = f, f * rng.uniform(0.998, 1.002)
        cx = (w - 1) / 2 + rng.uniform(-20, 20)
        cy = (h - 1) / 2 + rng.uniform(-20, 20)
        dist = np.array(
            [
                rng.uniform(-0.11, -0.07),
                rng.uniform(-0.02, 0.06),
                rng.uniform(-8e-4, 8e-4),
                rng.uniform(-8e-4, 8e-4),
                0.0,
            ]
        )
        height = rng.uniform(0.95, 1.05)
        tilt, az = np.deg2rad(rng.uniform(1.0, 6.0)), rng.uniform(0, 2 * np.pi)
        yaw = np.deg2rad(rng.uniform(-4.0, 4.0))
        aim = np.array([*STATION_TARGET_XY, 0.0]) + np.array([*rng.uniform(-0.03, 0.03, 2), 0.0])
    K = np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])
    axis = np.array([np.sin(tilt) * np.cos(az), np.sin(tilt) * np.sin(az), -np.cos(tilt)])
    position = aim - axis * (height / np.cos(tilt))
    T = looking_down(position, yaw=yaw, tilt=tilt, tilt_azimuth=az)
    return CameraModel(
        width=w, height=h, camera_matrix=K, distortion=dist, name="fixed", base_from_camera=T
    )


def wrist_camera() -> CameraModel:
    """The wrist camera with ``flange_from_camera`` set (640x480, f = 900 px)."""
    w, h = WRIST_SIZE
    K = np.array([[WRIST_F, 0.0, (w - 1) / 2], [0.0, WRIST_F, (h - 1) / 2], [0.0, 0.0, 1.0]])
    return CameraModel(
        width=w,
        height=h,
        camera_matrix=K,
        distortion=np.array(WRIST_DIST),
        name="wrist",
        flange_from_camera=WRIST_FLANGE_FROM_CAMERA.copy(),
    )


def wrist_height_for(mm_per_px: float, camera: CameraModel | None = None) -> float:
    """Camera height above the top face that gives ``mm_per_px`` at the image centre."""
    cam = camera or wrist_camera()
    return float(mm_per_px * 1e-3 * cam.fx)


def wrist_view_pose(
    scene: FrameScene,
    corner_index: int,
    rng: np.random.Generator | None = None,
    height_m: float | None = None,
    *,
    camera: CameraModel | None = None,
    along: float | None = None,
) -> Array:
    """base_from_camera "above the corner": looking straight down on the seam of corner
    ``corner_index`` from ``height_m`` above the profile's top face.

    Without ``rng``: centred on the seam at fraction ``along`` (default 0.5) of its length from
    the outer vertex, image x along the seam, no tilt, height 0.25 m (or ``height_m``).
    With ``rng``: centre at a random fraction 0.1-0.8 of the seam plus up to 15 mm off it, any
    yaw, tilt up to 5 degrees, and a height giving 0.2-0.35 mm/px unless ``height_m`` is given.
    """
    c = scene.corners[corner_index]
    cam = camera or wrist_camera()
    if rng is None:
        frac = 0.5 if along is None else along
        offset = np.zeros(2)
        d = scene._dir_to_base(c.direction_local)
        yaw = float(np.arctan2(d[1], d[0]))
        tilt, az = 0.0, 0.0
        h = WRIST_DEFAULT_HEIGHT_M if height_m is None else height_m
    else:
        frac = rng.uniform(0.1, 0.8) if along is None else along
        offset = rng.uniform(-0.015, 0.015, 2)
        yaw = rng.uniform(0, 2 * np.pi)
        tilt, az = np.deg2rad(rng.uniform(0.0, 5.0)), rng.uniform(0, 2 * np.pi)
        h = wrist_height_for(rng.uniform(*WRIST_MM_PER_PX), cam) if height_m is None else height_m
    centre_local = c.from_corner(np.array([frac * c.length, 0.0]))
    centre = scene.local_to_base([*centre_local, scene.profile_height])
    centre[:2] += offset
    axis = np.array([np.sin(tilt) * np.cos(az), np.sin(tilt) * np.sin(az), -np.cos(tilt)])
    position = centre - axis * (h / np.cos(tilt))
    return looking_down(position, yaw=yaw, tilt=tilt, tilt_azimuth=az)


def mm_per_px_at(camera: CameraModel, world_from_camera: Array, plane_z: float) -> float:
    """Ground sampling distance (mm per pixel) at the image centre on the plane z = plane_z."""
    from calibration.camera import back_project_to_plane

    c = np.array([[camera.cx, camera.cy], [camera.cx + 1.0, camera.cy]])
    p = back_project_to_plane(camera, c, world_from_camera, plane_z)
    return float(np.linalg.norm(p[1] - p[0]) * 1e3)
