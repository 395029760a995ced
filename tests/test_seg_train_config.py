"""TrainConfig: frozen, nested augmentation, YAML in the nested form, the flat form still loading."""

import dataclasses
import re
from pathlib import Path

import pytest
import yaml

from sunkit.errors import ValidationError
from sunkit.seg.augment import AugmentConfig
from sunkit.seg.train_config import AUGMENT_FIELDS, TrainConfig

ROOT = Path(__file__).resolve().parents[1]
RECIPES = ROOT / "benchmarks" / "recipes"


def test_train_config_yaml_round_trip(tmp_path):
    cfg = TrainConfig(data="x.csv", epochs=7, classes=[1], cos_lr=True, augment=AugmentConfig(zoom=0.5))
    back = TrainConfig.from_yaml(cfg.to_yaml(tmp_path / "c.yaml"))
    assert back == cfg


def test_train_config_unknown_field_raises():
    with pytest.raises(ValidationError, match="unknown field"):
        TrainConfig.from_dict({"data": "x.csv", "epoch": 3})
    with pytest.raises(ValidationError, match="unknown augment field"):
        TrainConfig.from_dict({"data": "x.csv", "augment": {"zoomm": 0.5}})


def test_train_config_is_frozen_and_nests_the_augmentation():
    cfg = TrainConfig(data="x.csv", classes=[0, 1])
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.epochs = 3
    assert cfg.classes == (0, 1) and isinstance(cfg.augment, AugmentConfig) and cfg.augment == AugmentConfig()
    assert not set(AUGMENT_FIELDS) & {f.name for f in dataclasses.fields(TrainConfig)}
    assert hash(cfg) == hash(TrainConfig(data="x.csv", classes=(0, 1)))


def test_train_config_writes_the_nested_form(tmp_path):
    cfg = TrainConfig(data="x.csv", classes=[1], augment=AugmentConfig(zoom=0.6, blur=0.2))
    values = yaml.safe_load(cfg.to_yaml(tmp_path / "c.yaml").read_text())
    assert values["augment"]["zoom"] == 0.6 and values["augment"]["blur"] == 0.2 and values["classes"] == [1]
    assert not set(AUGMENT_FIELDS) & set(values)
    assert values == cfg.to_dict()


def test_train_config_flat_form_loads_into_the_nested_one():
    flat = {"data": "x.csv", "epochs": 5, "zoom": 0.7, "zoom_min": 1.1, "mosaic": 0.5, "init_classes": [1],
            "init_weights": "w.pt"}
    cfg = TrainConfig.from_dict(flat)
    assert cfg.augment == AugmentConfig(zoom=0.7, zoom_min=1.1, mosaic=0.5) and cfg.epochs == 5
    assert cfg.init_classes == (1,)
    assert TrainConfig.from_dict(cfg.to_dict()) == cfg
    # a flat key wins over the same key under augment
    assert TrainConfig.from_dict({"augment": {"zoom": 0.2, "blur": 0.1}, "zoom": 0.3}).augment == AugmentConfig(
        zoom=0.3, blur=0.1)


def test_train_config_flat_form_of_older_checkpoints_loads():
    # older checkpoints stored the config flat, with the resolved values inside it under `_resolved`
    flat = dict(TrainConfig(data="x.csv").to_dict())
    flat.update(flat.pop("augment"))
    flat.update(optimizer="AdamW", lr0=0.001667, momentum=0.9, warmup_bias_lr=0.0,
                _resolved={"optimizer_auto": {"iterations": 3, "chosen": "AdamW"}, "n_train": 4})
    cfg = TrainConfig.from_dict(flat)
    assert cfg.optimizer == "AdamW" and cfg.lr0 == 0.001667 and cfg.augment == AugmentConfig()
    assert "_resolved" not in cfg.to_dict()


def test_train_config_replace_validates_the_new_value():
    cfg = TrainConfig(data="x.csv")
    assert cfg.replace(epochs=3).epochs == 3 and cfg.epochs == 100
    with pytest.raises(ValidationError, match="imgsz"):
        cfg.replace(imgsz=100)
    with pytest.raises(ValidationError, match="field blur expected a probability"):
        cfg.replace(blur=1.5)
    with pytest.raises(ValidationError, match="field noise expected a number >= 0"):
        cfg.replace(noise=-1.0)
    with pytest.raises(ValidationError, match="field zoom expected"):
        TrainConfig(data="x.csv", augment=AugmentConfig(zoom=1.5)).validate()
    with pytest.raises(ValidationError, match="field zoom_min expected"):
        cfg.replace(augment=AugmentConfig(zoom=0.5, zoom_min=2.0, zoom_max=1.5))
    # augmentation fields by their own names
    assert cfg.replace(zoom=0.5).augment == AugmentConfig(zoom=0.5) and cfg.augment.zoom == 0.0


def _steps() -> list[Path]:
    return sorted(RECIPES.glob("mbla-yolo.[0-9]-*.train.yaml"))


def test_every_recipe_loads_and_round_trips(tmp_path):
    recipes = sorted(RECIPES.glob("*.train.yaml"))
    assert len(recipes) >= 5
    for path in recipes:
        cfg = TrainConfig.from_yaml(path)
        assert TrainConfig.from_yaml(cfg.to_yaml(tmp_path / path.name)) == cfg, path.name
        flat = yaml.safe_load(path.read_text())
        for name in set(flat) & set(AUGMENT_FIELDS):
            assert getattr(cfg.augment, name) == flat[name], (path.name, name)


def test_shipped_recipes_are_valid_and_chain_their_steps():
    steps = _steps()
    assert len(steps) == 5
    whole, zoom1, zoom2, zoom3, zoom4 = (TrainConfig.from_yaml(p) for p in steps)
    assert whole.init_weights is None
    # each step starts from the previous step's export, as `make weights` writes them
    assert zoom1.init_weights == "runs/train_mbla/mbla-yolo-whole-images.pt"
    assert zoom2.init_weights == "runs/train_zoom/mbla-yolo-zoom-finetune-1.pt"
    assert zoom3.init_weights == f"{zoom2.out}/mbla-yolo-zoom-finetune-2.pt"
    assert zoom4.init_weights == f"{zoom3.out}/mbla-yolo-zoom-finetune-3.pt"
    make = (ROOT / "Makefile").read_text()
    assert "export_weights('runs/train_zoom/last.pt', 'runs/train_zoom/mbla-yolo-zoom-finetune-1.pt')" in make
    assert f"export_weights('{zoom2.out}/last.pt', '{zoom3.init_weights}')" in make
    assert f"export_weights('{zoom3.out}/last.pt', '{zoom4.init_weights}')" in make
    assert f"export_weights('{zoom4.out}/last.pt', 'sunkit/weights/mbla-yolo.pt')" in make
    # the steps run in this order, each written before the next one reads it
    configs = re.findall(r"--config \S*?(mbla-yolo\.[0-9]-\S+\.train\.yaml)", make)
    assert configs == [p.name for p in steps]
    assert len({zoom1.out, zoom2.out, zoom3.out, zoom4.out}) == 4
    assert all(s.augment.zoom > 0 and s.time_budget_min is None for s in (zoom2, zoom3, zoom4))
    assert zoom1.augment.zoom > 0
