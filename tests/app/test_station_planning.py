"""The cleaning pass the station plans from a seam centerline: it must follow the seam's real
waviness, not smooth it away (path RMS against the true seam, the figure the demo reports)."""

from __future__ import annotations

import itertools

import numpy as np

from app.planning.planner import plan
from app.sim_world import path_rms_error
from app.station import planner_config
from app.station_config import CleaningConfig


def _wavy_seam(step: float = 0.00027) -> np.ndarray:
    """A 160 mm seam that wanders 0.5 mm at 12 mm and 0.3 mm at 30 mm (as the sim's flash
    does), sampled at the wrist camera's pixel pitch on the top face (z = 80 mm)."""
    s = np.arange(0.0, 0.16, step)
    n = 0.0005 * np.sin(2 * np.pi * s / 0.012) + 0.0003 * np.sin(2 * np.pi * s / 0.03 + 1.0)
    return np.column_stack([s, n, np.full_like(s, 0.08)])


def _cut(toolpath) -> np.ndarray:
    """The tool-on path densely sampled between waypoints (what the robot moves along)."""
    p = toolpath.positions[toolpath.tool_on]
    t = np.linspace(0.0, 1.0, 20, endpoint=False)[:, None]
    return np.concatenate([a + t * (b - a) for a, b in itertools.pairwise(p)])


def test_the_planned_cut_follows_a_wavy_seam_within_a_tenth_of_a_millimetre() -> None:
    rng = np.random.default_rng(1)
    line = _wavy_seam()
    seen = line.copy()
    seen[:, 1] += rng.normal(0.0, 0.05e-3, len(seen))  # sub-pixel centerline noise
    config = planner_config(CleaningConfig(), np.array([1.0, 0.0, 0.0]))
    toolpath = plan(seen, (0.0, 0.0, 1.0), config)
    assert path_rms_error([_cut(toolpath)], line) < 0.1e-3


def test_the_cleaning_settings_reach_the_planner() -> None:
    c = CleaningConfig(centerline_noise_m=0.0001, path_tolerance_m=0.0002, spacing_m=0.003)
    config = planner_config(c, np.array([0.0, 1.0, 0.0]))
    assert config.noise_m == 0.0001 and config.dp_tolerance_m == 0.0002
    assert config.spacing_m == 0.003 and config.hold_axis == (0.0, 1.0, 0.0)
