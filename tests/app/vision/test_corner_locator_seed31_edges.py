"""Outer edges lost at full resolution on the simulated station with seeds 31 and 11
(``configs/station_sim.yaml`` with another ``sim.seed``): corners flagged "no corner whose
two edges are both found at full resolution" or "corner not certain enough (... edge fit)".

* The foot of a stronger step: a wall band or a penumbra narrower than the inside window
  (2-5 px) puts the edge's own transition inside the step at its foot, which then passes
  for top-face colour. The foot was chosen (the outermost such step), the edge's maximum lay
  outside its sub-pixel window: no points, or a fifth of them (low edge fit). Now every
  step needs flat colour just inside it, no stronger step there (weak steps already did).
* A cast shadow of nearly the top face's colour beyond a dark wall band (anthracite on a
  light table): the table-to-shadow step has top-face colour inside it and was chosen; the
  wall band inside it then failed the off-colour check and the hypothesis was dropped. Now
  a step with other colour wider than a groove inside it is no top edge.
* Low contrast (~25 grey levels) and a top face a few per cent brighter at its edge than
  mid-member, where its colour is measured: the inside missed the 35 % of the contrast.
  Now the inside may match up to the face's shading when the outside does not.
* A specular highlight on one member of a glossy wood corner: the two members' top faces
  differ by a gain and added white, not a gain alone. Now that counts as one top face.
"""

from __future__ import annotations

import numpy as np
import pytest

from app.vision.corner_locator import _colour_difference
from tests.app.vision.recorded_profiles import choose_on, load_profiles
from tests.app.vision.sim_corners import assert_located

# Median cross-profiles recorded from _refine_edge (offsets in px, positive into the top
# face) on the real member edges of the flagged corners; "was" is the old step choice.
PROFILES = load_profiles("seed31_seed11_edges.json")
EXPECTED = {
    # name: (offset px, tolerance px)
    "thin_wall_band_foot": (1.07, 0.5),  # was the wall band's foot at -1.9 px
    "shadow_of_top_colour": (2.12, 0.5),  # was the shadow's edge at -23.9 px
    "wide_ramp_wall": (1.54, 0.5),  # was the ramp's outer maximum at -2.0 px
    "penumbra_ramp": (1.54, 0.5),  # was the penumbra's maximum at -2.0 px
    "low_contrast_glossy_member": (-1.47, 0.5),  # was the same step, unmatched
    # was unmatched; the edge's derivative is flat over -1..+1 px (the choice in it is noise)
    "low_contrast_uneven_top": (-0.87, 1.6),
}


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_step_choice_on_seed31_seed11_edges(name: str) -> None:
    case = PROFILES[name]
    offset, matched = choose_on(case)
    want, tol = EXPECTED[name]
    assert matched, case["shows"]
    assert offset == pytest.approx(want, abs=tol), case["shows"]


def test_a_highlighted_member_is_the_same_top_face() -> None:
    case = PROFILES["low_contrast_glossy_member"]
    a, b = (np.asarray(c) for c in case["member_top_colours"])
    # the locator's test: within half the larger contrast (or 15 grey levels)
    limit = max(0.5 * max(case["member_contrasts"]), 15.0)
    assert float(np.linalg.norm(a - b)) > limit  # as they are: two materials
    assert _colour_difference(a, b) < 6.0  # up to a gain and a highlight: one
    assert _colour_difference(b, a) < 6.0


def test_a_highlight_does_not_match_another_hue() -> None:
    # the orange table beside that red wood member, and a grey table: still apart
    top = np.array([105.5, 115.7, 196.2])
    for table in (np.array([98.0, 147.0, 215.0]), np.array([190.0, 190.0, 190.0])):
        assert _colour_difference(table, top) > 15.0
        assert _colour_difference(top, table) > 15.0


@pytest.mark.parametrize(
    ("seed", "frame", "corner"),
    [(31, 2, 3), (31, 8, 1), (31, 13, 1), (31, 15, 2), (31, 16, 1), (11, 10, 1)],
)
def test_flagged_sim_corner_is_located(seed: int, frame: int, corner: int) -> None:
    assert_located(seed, frame, corner)
