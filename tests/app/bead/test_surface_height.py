"""Surface fit under a bead, and bead height measured on an analytic bead."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from app.bead.height import grinding_layers, measure_profile
from app.bead.surface import fit_spline, fit_surface


def _cylinder_with_bead(radius: float, h: float, w: float, noise: float, seed: int = 0):
    """Convex cylinder (axis along y) with a parabolic bead along its crest; metres."""
    rng = np.random.default_rng(seed)
    u = rng.uniform(-0.035, 0.035, 20000)
    v = rng.uniform(-0.035, 0.035, 20000)
    a = u / radius
    base = np.column_stack([radius * np.sin(a), v, radius * (np.cos(a) - 1)])
    normal = np.column_stack([np.sin(a), np.zeros_like(a), np.cos(a)])
    d = np.abs(u - 0.005)
    bump = np.where(d < w / 2, h * (1 - (2 * d / w) ** 2), 0.0)
    pts = base + normal * bump[:, None] + rng.normal(0, noise, (len(u), 1)) * normal
    return pts, bump > 0


def test_penalised_spline_bridges_a_gap_on_a_cylinder() -> None:
    rng = np.random.default_rng(0)
    uv = rng.uniform(-0.04, 0.04, (15000, 2))
    r = 0.051
    w = np.sqrt(r * r - uv[:, 0] ** 2) - r
    weights = (np.abs(uv[:, 0] - 0.01) > 0.0085).astype(float)
    s = fit_spline(uv, w, weights, uv.min(0), uv.max(0), 0.014)
    gap = np.abs(uv[:, 0] - 0.01) < 0.002
    assert abs(float((s(uv) - w)[gap].mean())) < 0.02e-3


def test_fit_excludes_the_bead_and_finds_its_side() -> None:
    pts, on_bead = _cylinder_with_bead(0.08, 1.5e-3, 8e-3, 0.05e-3)
    for flip in (1.0, -1.0):  # the same part seen from the other side of its frame
        fit = fit_surface(pts * [1, 1, flip])
        r = fit.model.residual(pts * [1, 1, flip])
        assert np.median(r[on_bead]) > 0.5e-3
        assert abs(float(np.median(r[~on_bead]))) < 0.03e-3
        assert fit.excluded[on_bead].mean() > 0.95


def test_height_of_an_analytic_bead() -> None:
    rng = np.random.default_rng(3)
    uv = rng.uniform(-0.02, 0.02, (20000, 2))
    h, w = 1.2e-3, 8e-3
    d = np.abs(uv[:, 1] - 0.001)
    res = np.where(d < w / 2, h * (1 - (2 * d / w) ** 2), 0.0) + rng.normal(0, 0.1e-3, len(uv))
    bead = d < w / 2
    path = np.column_stack([np.linspace(-0.015, 0.015, 61), np.zeros(61)])
    prof = measure_profile(path, uv, res, bead)
    ok = np.isfinite(prof.height)
    assert ok.mean() > 0.9
    assert abs(np.nanmean(prof.height) - h) < 0.04e-3
    assert abs(np.nanmean(prof.offset) - 0.001) < 0.1e-3
    assert abs(np.nanmean(prof.half_width) * 2 - w) < 0.8e-3


@settings(max_examples=40)
@given(st.floats(0.05e-3, 4e-3), st.floats(0.2e-3, 1e-3))
def test_grinding_layers_remove_at_most_the_cut_and_end_on_the_surface(
    hmax: float, cut: float
) -> None:
    height = hmax * (0.5 + 0.5 * np.sin(np.linspace(0, 3, 50)) ** 2)
    layers = grinding_layers(height, cut)
    prev = height
    for off in layers:
        assert np.all(off >= 0) and np.all(prev - off <= cut + 1e-12)
        prev = off
    assert np.allclose(layers[-1], 0.0)
