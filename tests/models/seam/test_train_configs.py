"""Every seam training recipe in configs/ loads as a TrainConfig, and make train-default's stages
name recipes that exist: a typo in a key would otherwise surface hours into a reproduction run."""

from pathlib import Path

import pytest

from app.config import load_config
from models.seam import train_default
from models.seam.augment import AugmentConfig
from models.seam.train import TrainConfig

CONFIGS = sorted((Path(__file__).resolve().parents[3] / "configs").glob("train_seam*.yaml"))


@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: p.name)
def test_recipe_loads(path: Path) -> None:
    cfg = load_config(path, TrainConfig)
    assert cfg.architecture
    AugmentConfig(**cfg.augment)  # no unknown augmentation key


def test_default_stages_name_existing_recipes() -> None:
    stages = [getattr(train_default, n) for n in dir(train_default) if n.startswith("CONFIG")]
    assert len(stages) >= 7
    assert all(p in CONFIGS for p in stages)


def test_restyle_stages_train_the_refiner_alone_with_restyled_seams() -> None:
    for path in (
        train_default.CONFIG_STAGE7,
        train_default.CONFIG_STAGE8,
        train_default.CONFIG_STAGE9,
    ):
        cfg = load_config(path, TrainConfig)
        assert cfg.refiner_fraction == 1.0
        assert cfg.augment["repaint_p"] > 0 and cfg.augment["redraw_p"] > 0


def test_stage_10_grows_the_row_context() -> None:
    cfg = load_config(train_default.CONFIG_STAGE10, TrainConfig)
    assert cfg.refiner == {"strip_context": True} and cfg.refiner_fraction == 1.0


def test_stage_11_trains_the_refiner_with_a_dice_per_crop() -> None:
    cfg = load_config(train_default.CONFIG_STAGE11, TrainConfig)
    assert cfg.refiner_dice == "crop" and cfg.refiner_edge_weight > 0
    assert cfg.refiner == {"strip_context": True} and cfg.refiner_fraction == 1.0


def test_stage_12_grows_a_full_resolution_block() -> None:
    cfg = load_config(train_default.CONFIG_STAGE12, TrainConfig)
    assert cfg.refiner == {"strip_context": True, "full_res_block": True}
    assert cfg.refiner_dice == "crop" and cfg.refiner_fraction == 1.0


def test_stage_13_grows_a_windowed_row_context() -> None:
    cfg = load_config(train_default.CONFIG_STAGE13, TrainConfig)
    assert cfg.refiner == {"strip_context": True, "full_res_block": True, "local_context": True}
    assert cfg.refiner_dice == "crop" and cfg.refiner_fraction == 1.0
    assert train_default.PARTLY_MIX["partly_cleaned_fraction"] > 0.5


def test_stage_9_draws_straight_even_seams() -> None:
    assert load_config(train_default.CONFIG_STAGE9, TrainConfig).augment["redraw_even_p"] > 0
