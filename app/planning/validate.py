"""Geometric sanity of a toolpath, before any robot-specific check.

The robot layer (app/robots/validation.py: IK, joint limits, speeds) calls this first. Blends
follow UR's rule for ``movel`` with radius r: r_i <= half the shorter of the two segments at
waypoint i, and r_i + r_{i+1} <= the segment between them; r = 0 at the first and last
waypoint and wherever the tool switches (it switches with the arm at rest).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from app.errors import SafetyError
from app.planning.toolpath import Toolpath

Array = NDArray[np.float64]

BLEND_EPS_M = 1e-9  # rounding allowance on blend comparisons


def blend_problems(positions: Array, radii: Array) -> list[str]:
    """UR's blend rule on a polyline; empty when legal."""
    problems: list[str] = []
    n = len(radii)
    if n == 0:
        return problems
    if np.any(radii < 0):
        problems.append(f"blend_radii: expected >= 0, got {float(radii.min())} m")
    if radii[0] > 0 or radii[-1] > 0:
        problems.append("blend_radii: expected 0 at the first and last waypoint")
    seg = np.linalg.norm(np.diff(positions, axis=0), axis=1)
    for i in range(1, n - 1):
        half = 0.5 * min(seg[i - 1], seg[i])
        if radii[i] > half + BLEND_EPS_M:
            problems.append(
                f"blend_radii[{i}]: {radii[i]:.6f} m exceeds half the shorter segment "
                f"({half:.6f} m)"
            )
    for i in range(n - 1):
        if radii[i] + radii[i + 1] > seg[i] + BLEND_EPS_M:
            problems.append(
                f"blend_radii[{i}] + [{i + 1}]: {radii[i] + radii[i + 1]:.6f} m exceeds the "
                f"segment ({seg[i]:.6f} m)"
            )
    return problems


def validate_geometry(toolpath: Toolpath, max_problems: int = 20) -> list[str]:
    """Everything wrong with a toolpath's geometry; an empty list means it is sane.

    Checks: at least two waypoints; finite numbers; rotation vectors that give orthonormal,
    right-handed matrices; positive speeds and accelerations; no coinciding consecutive
    waypoints; legal blends (above), with r = 0 where the tool switches; the tool runs only
    in a pass (pass_index >= 0).
    """
    tp = toolpath
    problems: list[str] = []
    n = len(tp)
    if n < 2:
        return [f"poses: expected at least 2 waypoints, got {n}"]
    for name in ("poses", "speeds", "accelerations", "blend_radii"):
        if not np.all(np.isfinite(getattr(tp, name))):
            problems.append(f"{name}: expected finite values, got NaN or inf")
    if problems:
        return problems
    rv = tp.poses[:, 3:]
    if np.any(np.linalg.norm(rv, axis=1) > 2 * np.pi + 1e-9):
        problems.append("poses: rotation vector longer than 2 pi")
    R = Rotation.from_rotvec(rv).as_matrix()
    err = np.abs(np.einsum("nji,njk->nik", R, R) - np.eye(3)).max()
    if err > 1e-9 or np.any(np.linalg.det(R) < 0.999999):
        problems.append(f"poses: rotations not orthonormal (error {err:.2e})")
    if np.any(tp.speeds <= 0):
        problems.append(f"speeds: expected > 0, got {float(tp.speeds.min())} m/s")
    if np.any(tp.accelerations <= 0):
        problems.append(f"accelerations: expected > 0, got {float(tp.accelerations.min())} m/s^2")
    pos = tp.positions
    seg = np.linalg.norm(np.diff(pos, axis=0), axis=1)
    for i in np.flatnonzero(seg < 1e-7):
        problems.append(f"poses[{i}] and [{i + 1}]: coincide (a zero-length move)")
    problems.extend(blend_problems(pos, tp.blend_radii))
    switch = np.flatnonzero(tp.tool_on[1:] != tp.tool_on[:-1])  # the tool switches at i
    for i in switch:
        if tp.blend_radii[i] > 0:
            problems.append(f"blend_radii[{i}]: expected 0 where the tool switches")
    if np.any(tp.tool_on & (tp.pass_index < 0)):
        problems.append("tool_on: the tool runs on a transit move (pass_index -1)")
    return problems[:max_problems]


def require_valid_geometry(toolpath: Toolpath) -> None:
    """SafetyError naming the first problems, if any."""
    problems = validate_geometry(toolpath)
    if problems:
        more = f" (+{len(problems) - 3} more)" if len(problems) > 3 else ""
        raise SafetyError("toolpath: " + "; ".join(problems[:3]) + more)
