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


def test_shipped_station_configs_parse_and_agree_on_the_cleaning_geometry() -> None:
    from pathlib import Path

    from app.config import load_config
    from app.station_config import StationConfig

    root = Path(__file__).resolve().parents[2] / "configs"
    sim = load_config(root / "station_sim.yaml", StationConfig)
    real = load_config(root / "station_ur5e.yaml", StationConfig)
    assert real.robot.type == "ur_rtde" and sim.robot.type == "sim"
    # the real template spells out what the sim was measured with, except its own speed
    differs = {"speed_m_s"}
    for key, value in sim.cleaning.model_dump().items():
        if key not in differs:
            assert getattr(real.cleaning, key) == value, key
    assert real.cycle == sim.cycle
