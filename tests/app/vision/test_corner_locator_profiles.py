"""The locator's full-resolution step choice on cross-profiles, and its member-colour test.

Each profile is the median colour across an outer edge, as ``_refine_edge`` samples it
(offsets in px, positive into the top face), built from flat colour segments blurred like the
camera (sigma 1 px). The cases are the failure modes seen in the simulated station's demo
(seed 7) and its benchmark: a groove's flank taken for the outer edge, a strong step's ramp
taken for a wall top, a table-to-shadow step outside a narrow wall, a groove one wall band
inside a real edge, a wall as narrow as a groove beside a table of nearly the top's colour.
One demo corner (frame 3, corner 2: grooves, a visible wall, a cast shadow) is rendered and
located end to end.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.ndimage import gaussian_filter1d

from app.vision.corner_locator import _choose_step, _colour_difference
from tests.app.vision.recorded_profiles import choose_on, load_profiles

STEP = 0.5
OFFSETS = np.arange(-36.0, 36.0 + 1e-9, STEP)
GROOVE_PX = 5.6  # a 2.5 mm groove at ~1.45 px/mm plus blur, as _refine_edge computes it


def _profile(
    segments: list[tuple[float, tuple[float, float, float]]], noise: float = 0.0, seed: int = 0
) -> np.ndarray:
    """Colour along the offsets: each (start, BGR) holds from its start to the next one."""
    out = np.zeros((len(OFFSETS), 3))
    for start, colour in segments:
        out[start <= OFFSETS] = colour
    out = gaussian_filter1d(out, sigma=1.0 / STEP, axis=0, mode="nearest")
    if noise:
        out += np.random.default_rng(seed).normal(0.0, noise, out.shape)
    return out


def _choose(
    segments: list[tuple[float, tuple[float, float, float]]],
    ref: tuple[float, float, float],
    band_px: float,
    groove_px: float = GROOVE_PX,
    noise: float = 0.0,
) -> tuple[float, bool]:
    offset, _, matched, _ = _choose_step(
        _profile(segments, noise), OFFSETS, np.asarray(ref, dtype=np.float64), band_px, groove_px
    )
    return offset, matched


TOP = (106.0, 116.0, 163.0)  # mahogany top face (BGR)
GROOVE = (63.0, 72.0, 116.0)

# Median cross-profiles recorded from _refine_edge on the failing cases (the demo's frame 3
# corner 2 and benchmark scenes), with what the step choice must make of them.
PROFILES = load_profiles("profiles.json")
EXPECTED = {
    # name: (offset px or None, matched)
    "groove_flank": (None, False),  # was taken for the edge: a 36 mm wrong corner
    "strong_step_ramp": (8.03, True),  # was moved onto grain a wall band in: no edge there
    "strong_step_ramp_noisier": (8.03, True),
    "falling_step": (-0.25, True),  # the table-to-shadow step outside the wall was taken
    "groove_a_band_in": (-0.12, True),  # a groove's flank a wall band in: 12 mm wrong corner
    "narrow_wall": (4.28, True),  # a real edge must survive the groove test
    "wall_top": (3.66, True),  # the wall rule still finds the top edge inside a wall bottom
}


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_step_choice_on_recorded_profiles(name: str) -> None:
    case = PROFILES[name]
    offset, matched = choose_on(case)
    want_offset, want_matched = EXPECTED[name]
    assert matched is want_matched, case["shows"]
    if want_offset is not None:
        assert offset == pytest.approx(want_offset, abs=0.3), case["shows"]


def test_a_groove_flank_is_no_outer_edge() -> None:
    # top face | 3 px groove | top face: the groove's inner flank rises into top-face colour
    # and has a dark line outside, like an edge; past the line the top face resumes
    segments = [(-36.0, TOP), (-5.5, GROOVE), (-2.5, TOP)]
    _, matched = _choose(segments, TOP, band_px=9.6)
    assert not matched
    # without the groove test the flank passes for the edge
    offset, matched = _choose(segments, TOP, band_px=0.0, groove_px=0.0)
    assert matched and abs(offset + 2.5) < 1.0


def test_a_real_edge_beyond_which_the_table_lies_is_kept() -> None:
    segments = [(-36.0, (180.0, 190.0, 185.0)), (0.0, TOP)]
    offset, matched = _choose(segments, TOP, band_px=0.0)
    # the edge lies between the samples at -0.5 and 0 (-0.25): their derivatives tie, and
    # which wins depends on the last bit of the blur, so either sample is right
    assert matched and abs(offset + 0.25) <= 0.25 + 1e-9


def test_a_wall_bottom_still_yields_the_top_edge_a_band_inside() -> None:
    # dark table | wall of nearly the top's shade | top face: the outermost step with
    # top-face colour inside is the wall bottom; the top edge is the weak step a band in
    top = (200.0, 200.0, 200.0)
    segments = [(-36.0, (60.0, 60.0, 60.0)), (0.0, (178.0, 178.0, 178.0)), (6.0, top)]
    offset, matched = _choose(segments, top, band_px=6.0)
    assert matched and abs(offset - 6.0) < 0.75


def test_member_colours_compare_up_to_lighting_but_not_hue() -> None:
    # two members of one grey frame, one lit 25 % less (demo frame 13 corner 3)
    a, b = np.array([120.0, 115.4, 112.3]), np.array([161.1, 159.1, 154.7])
    assert _colour_difference(a, b) < 6.0 < float(np.linalg.norm(a - b))
    # a shadowed grey-green table beside a mahogany member: a hue apart, plain distance
    c, d = np.array([87.0, 90.0, 91.0]), np.array([122.0, 130.0, 176.0])
    assert _colour_difference(c, d) == pytest.approx(float(np.linalg.norm(c - d)))
    # beyond the allowed gain the plain distance counts too
    assert _colour_difference(0.4 * b, b) == pytest.approx(float(np.linalg.norm(0.6 * b)))


def test_demo_corner_with_grooves_wall_and_shadow_is_located() -> None:
    """Frame 3, corner 2 of ``configs/station_sim.yaml`` (seed 7), with the station's noise
    seed: three grooves, a visible wall and a cast shadow. The old locator found no corner."""
    from app.sim_world import SimWorld
    from app.vision.corner_locator import locate_corner
    from datasets.synthetic.cameras import fixed_camera
    from datasets.synthetic.render import render

    world = SimWorld(seed=7, tool_radius_m=0.0035, cluttered=False)
    world.present(3, 2)
    scene = world.current_scene()
    camera = fixed_camera()
    assert camera.base_from_camera is not None
    rng = np.random.default_rng([7, 3, 2, 0])  # Station.present reseeds the fixed camera so
    image = render(scene, camera, camera.base_from_camera, rng=rng).image
    result = locate_corner(image, camera, scene.profile_height)
    truth = scene.corner_truth(2)
    error = np.linalg.norm(result.corner_base_m[:2] - np.asarray(truth.outer_vertex_base)[:2])
    assert error < 1e-3
    cos = float(result.seam_direction_base @ np.asarray(truth.seam_direction_base)[:2])
    assert cos > np.cos(np.deg2rad(1.0))
