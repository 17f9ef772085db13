"""The planner's output: a validated-before-motion tool path the robot layer executes.

A ``Toolpath`` is a list of TCP waypoints in the robot base frame. Each waypoint carries the
linear speed and acceleration of the move that *arrives* at it, the blend radius UR's ``movel``
uses at it, and whether the tool runs during that move. Units: m, rad, m/s, m/s^2.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Toolpath:
    """Waypoints and per-move parameters.

    poses:        (N, 6) UR poses ``[x, y, z, rx, ry, rz]`` of the TCP in the base frame
    speeds:       (N,) m/s, the move into waypoint i (speeds[0]: the approach move)
    accelerations:(N,) m/s^2
    blend_radii:  (N,) m; 0 at the first and last waypoint (UR stops there)
    tool_on:      (N,) bool; True when the tool runs during the move into waypoint i
    pass_index:   (N,) int; which cleaning/grinding pass a waypoint belongs to (-1: transit)
    """

    poses: Array
    speeds: Array
    accelerations: Array
    blend_radii: Array
    tool_on: NDArray[np.bool_]
    pass_index: NDArray[np.int64]
    metadata: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        n = np.asarray(self.poses).reshape(-1, 6).shape[0]
        object.__setattr__(self, "poses", np.asarray(self.poses, dtype=np.float64).reshape(n, 6))
        for name, dtype in (
            ("speeds", np.float64),
            ("accelerations", np.float64),
            ("blend_radii", np.float64),
            ("tool_on", np.bool_),
            ("pass_index", np.int64),
        ):
            value = np.asarray(getattr(self, name), dtype=dtype).reshape(-1)
            if value.size == 1 and n != 1:
                value = np.full(n, value[0], dtype=dtype)
            if value.size != n:
                raise ValueError(f"Toolpath.{name}: expected {n} values, got {value.size}")
            object.__setattr__(self, name, value)

    def __len__(self) -> int:
        return int(self.poses.shape[0])

    @property
    def positions(self) -> Array:
        """(N, 3) TCP positions in metres."""
        return self.poses[:, :3]

    def to_dict(self) -> dict[str, Any]:
        return {
            "poses": self.poses.tolist(),
            "speeds": self.speeds.tolist(),
            "accelerations": self.accelerations.tolist(),
            "blend_radii": self.blend_radii.tolist(),
            "tool_on": self.tool_on.tolist(),
            "pass_index": self.pass_index.tolist(),
            "metadata": self.metadata,
        }

    @staticmethod
    def from_dict(data: dict[str, Any]) -> Toolpath:
        return Toolpath(
            poses=np.asarray(data["poses"], dtype=np.float64),
            speeds=np.asarray(data["speeds"], dtype=np.float64),
            accelerations=np.asarray(data["accelerations"], dtype=np.float64),
            blend_radii=np.asarray(data["blend_radii"], dtype=np.float64),
            tool_on=np.asarray(data["tool_on"], dtype=np.bool_),
            pass_index=np.asarray(data["pass_index"], dtype=np.int64),
            metadata=dict(data.get("metadata", {})),
        )
