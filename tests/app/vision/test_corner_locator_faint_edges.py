"""Faint outer edges at full resolution, and a coarse corner found from the wrong line.

Seen in the simulated station with seeds 11 and 23 (``configs/station_sim.yaml`` with another
``sim.seed``): corners flagged "no corner whose two edges are both found at full resolution"
and "corner not certain enough (... coarse/fine agreement ...)".

* A member whose table darkens softly towards it (a soft shadow, shading) has a weak outer
  edge: its colour derivative is a tenth of a sharp groove's a few mm inside the top face.
  The step choice dropped every step weaker than 28 % of the strongest one, so only the
  groove's flanks were left (no top-face edge: the corner was lost). Weak now counts
  against the strongest *top-face* step only.
* The 28 % floor also kept the ramp's own maxima out (a soft shadow running into a strong
  step): a weak step now counts only with flat colour just inside it (no stronger step
  there), else its inside lies on the strong step's transition and can pass for top face.
* The best coarse hypothesis can lie on a line of the top face ~20 mm inside the corner; its
  step search still reaches the real edges, so it refines to the right corner, far from its
  own coarse vertex (low coarse/fine agreement: flagged). A next hypothesis that refines to
  the same corner from a coarse vertex near it is taken instead.
"""

from __future__ import annotations

import pytest

from tests.app.vision.recorded_profiles import choose_on, load_profiles
from tests.app.vision.sim_corners import assert_located

# Median cross-profiles recorded from _refine_edge (offsets in px, positive into the top
# face) on the real member edges of the two corners, and where that edge's step lies.
PROFILES = load_profiles("faint_edges.json")
EXPECTED = {
    "faint_edge_strong_groove": 1.54,  # was: the groove at 17.5 px, unmatched
    # was: the groove at 20.5 px, unmatched; not the ramp's own maximum at -0.5 px either
    # (its inside reaches the edge, so it has top-face colour inside too)
    "faint_edge_shadow_ramp_groove": 3.03,
    # the old floor's case, kept: the ramp's maximum at -1.9 px, the band's step inside it
    "ramp_foot_of_dark_band": 9.6,
}


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_step_choice_on_faint_edges(name: str) -> None:
    case = PROFILES[name]
    offset, matched = choose_on(case)
    assert matched, case["shows"]
    assert offset == pytest.approx(EXPECTED[name], abs=0.5), case["shows"]


@pytest.mark.parametrize(
    ("seed", "frame", "corner"),
    [
        (23, 9, 2),  # grey on a light table, cast shadow, grooves: the faint-edge case
        (11, 8, 3),  # a soft shadow ramp into a low-contrast edge, grooves
        (23, 9, 1),  # coarse vertex on a top-face line 20 mm in: the coarse/fine case
    ],
)
def test_sim_corner_is_located(seed: int, frame: int, corner: int) -> None:
    assert_located(seed, frame, corner)
