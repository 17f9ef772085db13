"""The cycle's seam-score gate: the model's own operating threshold unless the config sets one."""

from __future__ import annotations

from types import SimpleNamespace

from app.station import Station
from app.station_config import CycleConfig


def _station(cycle: CycleConfig, segmenter: object) -> Station:
    station = Station.__new__(Station)  # settings() needs only the config and the segmenter
    station.config = SimpleNamespace(cycle=cycle)  # type: ignore[assignment]
    station.segmenter = segmenter
    return station


def test_seam_gate_defaults_to_the_models_threshold() -> None:
    model = SimpleNamespace(score_threshold=0.83)
    assert _station(CycleConfig(), model).settings().min_seam_score == 0.83


def test_seam_gate_from_the_config_wins() -> None:
    model = SimpleNamespace(score_threshold=0.83)
    assert _station(CycleConfig(min_seam_score=0.6), model).settings().min_seam_score == 0.6


def test_seam_gate_without_a_model_threshold() -> None:
    assert _station(CycleConfig(), object()).settings().min_seam_score == 0.5
