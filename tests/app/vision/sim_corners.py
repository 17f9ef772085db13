"""A simulated-station corner's fixed-camera image, rendered as the station renders it."""

from __future__ import annotations

from typing import Any

import numpy as np


def render_corner(seed: int, frame: int, corner: int) -> tuple[Any, Any, np.ndarray]:
    """(scene, fixed camera, image) of ``corner`` of ``frame`` in the sim with ``seed``
    (``configs/station_sim.yaml``'s ``sim.seed``), with the station's camera noise."""
    from app.sim_world import SimWorld
    from datasets.synthetic.cameras import fixed_camera
    from datasets.synthetic.render import render

    world = SimWorld(seed=seed, tool_radius_m=0.0035, cluttered=False)
    world.present(frame, corner)
    scene = world.current_scene()
    camera = fixed_camera()
    assert camera.base_from_camera is not None
    rng = np.random.default_rng([seed, frame, corner, 0])  # as Station.present reseeds it
    image = render(scene, camera, camera.base_from_camera, rng=rng).image
    return scene, camera, image


def assert_located(seed: int, frame: int, corner: int) -> None:
    """The corner's located vertex within 1 mm of the truth, its seam direction within 1°,
    with a confidence above 0.5."""
    from app.vision.corner_locator import locate_corner

    scene, camera, image = render_corner(seed, frame, corner)
    result = locate_corner(image, camera, scene.profile_height)
    truth = scene.corner_truth(corner)
    error = np.linalg.norm(result.corner_base_m[:2] - np.asarray(truth.outer_vertex_base)[:2])
    assert error < 1e-3
    assert result.confidence > 0.5
    cos = float(result.seam_direction_base @ np.asarray(truth.seam_direction_base)[:2])
    assert cos > np.cos(np.deg2rad(1.0))
