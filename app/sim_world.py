"""The simulated world behind the sim station: the frame on the table, the line that presents
one corner at a time under the fixed camera, and cleaning where the tool actually passed.

A real corner-cleaning line turns or shifts the frame so that each corner comes into the work
area in turn; here ``present`` re-poses the same frame (its flash state kept) so corner k lies
somewhere in the 240 mm work square, in any of four orientations +-25 degrees.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from datasets.synthetic.scene import STATION_TARGET_XY, TARGET_SQUARE_M, FrameScene, sample_scene

Array = NDArray[np.float64]


def _rz(theta: float, t_xy: Array) -> Array:
    c, s = np.cos(theta), np.sin(theta)
    T = np.eye(4)
    T[:2, :2] = [[c, -s], [s, c]]
    T[:2, 3] = t_xy
    return T


class SimWorld:
    def __init__(
        self,
        seed: int,
        tool_radius_m: float,
        cluttered: bool | None = None,
        clean_tolerance_m2: float = 0.3e-6,
    ) -> None:
        self.seed = seed
        self.clean_tolerance_m2 = clean_tolerance_m2
        self.tool_radius_m = tool_radius_m
        self.cluttered = cluttered
        self.scene: FrameScene | None = None
        self.frame_id: int | None = None

    def load_frame(self, frame_id: int) -> FrameScene:
        """A new frame arrives (seeded by frame id, so a resumed run sees the same frames)."""
        rng = np.random.default_rng([self.seed, frame_id])
        self.scene = sample_scene(rng, cluttered=self.cluttered)
        self.frame_id = frame_id
        return self.scene

    def present(self, frame_id: int, corner_index: int) -> None:
        if self.frame_id != frame_id or self.scene is None:
            self.load_frame(frame_id)
        assert self.scene is not None
        rng = np.random.default_rng([self.seed, frame_id, corner_index, 7])
        corner = self.scene.corners[corner_index]
        d = corner.direction_local
        k = int(rng.integers(0, 4))
        want = np.pi / 4 + k * np.pi / 2 + rng.uniform(-1, 1) * np.deg2rad(25.0)
        theta = want - float(np.arctan2(d[1], d[0]))
        half = TARGET_SQUARE_M / 2
        target_xy = np.asarray(STATION_TARGET_XY) + rng.uniform(-half, half, 2)
        R = _rz(theta, np.zeros(2))[:2, :2]
        self.scene.base_from_frame = _rz(theta, target_xy - R @ corner.outer_local)
        self.scene.target_corner = corner_index

    def current_scene(self) -> FrameScene:
        if self.scene is None:
            raise RuntimeError("no frame on the table: call present() first")
        return self.scene

    def cut(self, tool_tip_points_base: Array) -> float:
        """Remove flash along the executed tool-tip polyline; returns the area removed (m^2)."""
        return self.current_scene().remove_flash(tool_tip_points_base, self.tool_radius_m)

    def truth(self, corner_index: int, executed: list[Any]) -> dict[str, Any]:
        """What only the simulator knows: flash left, and how far the cut was from the seam.

        ``path_rms_error_mm`` is over the passes that followed a seam centerline; passes over
        leftover specks aim at the specks, not the seam, and are counted apart."""
        truth = self.current_scene().corner_truth(corner_index)
        out: dict[str, Any] = {
            "residual_flash_mm2": round(truth.flash_area_m2 * 1e6, 3),
            "clean": truth.flash_area_m2 <= self.clean_tolerance_m2,
            "residual_passes": sum(p.kind == "residual" for p in executed),
        }
        seam = [p.points for p in executed if p.kind == "seam" and len(p.points)]
        if seam:
            rms = path_rms_error(seam, truth.seam_centerline_base)
            out["path_rms_error_mm"] = round(rms * 1e3, 4) if np.isfinite(rms) else None
        return out


def path_rms_error(executed: list[Array], centerline: Array) -> float:
    """RMS distance (m) from the executed tool-on path to the true seam centerline, over the
    part of the path that lies along the seam (lead-in and lead-out beyond its ends excluded)."""
    from shapely.geometry import LineString, Point

    line = LineString(centerline)
    length = line.length
    d2: list[float] = []
    for path in executed:
        for p in np.asarray(path, dtype=np.float64).reshape(-1, 3):
            s = line.project(Point(p))
            if 0.0 < s < length:
                d2.append(line.distance(Point(p)) ** 2 + (p[2] - centerline[0, 2]) ** 2)
    return float(np.sqrt(np.mean(d2))) if d2 else float("nan")
