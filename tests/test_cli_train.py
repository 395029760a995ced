"""``sunkit train`` and ``sunkit ablation``: options and field overrides reach the library calls."""

from pathlib import Path

import pandas as pd
import pytest
from typer.testing import CliRunner

import sunkit.seg.ablation as ablation
import sunkit.seg.train as seg_train
import sunkit.seg.weights as seg_weights
from sunkit.cli import app
from sunkit.cli.train import parse_field_options, parse_value
from sunkit.errors import ValidationError
from sunkit.seg.augment import AugmentConfig
from sunkit.seg.train_config import TrainConfig

runner = CliRunner()


@pytest.fixture
def calls(monkeypatch, tmp_path):
    seen = {}

    def fake_train(cfg):
        seen["config"] = cfg
        return tmp_path / "best.pt"

    def fake_export(checkpoint, out_path):
        seen["export"] = (Path(checkpoint), Path(out_path))
        return Path(out_path)

    monkeypatch.setattr(seg_train, "train", fake_train)
    monkeypatch.setattr(seg_weights, "export_weights", fake_export)
    return seen


def test_parse_value_reads_yaml_and_floats():
    assert parse_value("1e-3") == 0.001 and parse_value("[1]") == [1] and parse_value("null") is None
    assert parse_value("true") is True and parse_value("mbla-yolo") == "mbla-yolo" and parse_value("8") == 8
    assert parse_field_options(["--lr0", "1e-3", "--time-budget-min=5", "--zoom", "0.5"]) == {
        "lr0": 0.001, "time_budget_min": 5, "zoom": 0.5}
    with pytest.raises(ValidationError, match="expected --FIELD VALUE"):
        parse_field_options(["stray"])
    with pytest.raises(ValidationError, match="missing value"):
        parse_field_options(["--lr0"])


def test_train_command_config_file_and_field_overrides(calls, tmp_path):
    recipe = TrainConfig(data="d.csv", epochs=7, augment=AugmentConfig(zoom=0.6)).to_yaml(tmp_path / "r.yaml")
    res = runner.invoke(app, ["train", "--config", str(recipe), "--epochs", "3", "--lr0", "1e-3", "--zoom", "0.5",
                              "--classes", "[1]", "--time_budget_min", "60", "--export", str(tmp_path / "w.pt")])
    assert res.exit_code == 0, res.output
    cfg = calls["config"]
    assert (cfg.data, cfg.epochs, cfg.lr0, cfg.augment.zoom, cfg.classes, cfg.time_budget_min) == (
        "d.csv", 3, 0.001, 0.5, (1,), 60)
    assert not cfg.resume
    assert calls["export"] == (tmp_path / "best.pt", tmp_path / "w.pt")
    assert "wrote" in res.output and "exported" in res.output


def test_train_command_resume_flag_and_bad_fields(calls, tmp_path):
    res = runner.invoke(app, ["train", "--data", "d.csv", "--out", str(tmp_path / "run"), "--resume"])
    assert res.exit_code == 0 and calls["config"].resume and calls["config"].out == str(tmp_path / "run")
    assert "export" not in calls
    res = runner.invoke(app, ["train", "--data", "d.csv", "--epoch", "3"])
    assert res.exit_code == 2 and "unknown field(s) epoch" in res.output
    res = runner.invoke(app, ["train", "--data", "d.csv", "--blur", "1.5"])
    assert res.exit_code == 2 and "field blur expected a probability" in res.output


def test_ablation_command_line_passes_set_overrides_into_the_recipe(tmp_path, monkeypatch):
    seen = {}

    def fake_run(samples_csv, out_dir, *, recipe, **kw):
        seen["recipe"], seen["kw"] = recipe, kw
        seen["config"] = recipe.train_config(data="d.csv", variant="mbla-yolo", out=str(out_dir), classes=None,
                                             progress=False)
        return pd.DataFrame([{"variant": "mbla-yolo"}])

    monkeypatch.setattr(ablation, "run_ablation", fake_run)
    res = runner.invoke(app, ["ablation", "d.csv", "--out", str(tmp_path), "--epochs", "3", "--set", "nbs=8",
                              "--set", "zoom=0.5", "--set", "lr0=1e-3", "--variant", "mbla-yolo", "--eval-split",
                              "all", "--combined", "-q"])
    assert res.exit_code == 0, res.output
    assert seen["recipe"].overrides == {"nbs": 8, "zoom": 0.5, "lr0": 0.001}
    cfg = seen["config"]
    assert (cfg.nbs, cfg.augment.zoom, cfg.lr0, cfg.epochs) == (8, 0.5, 0.001, 3)
    # options not given keep the recipe's defaults, except max_batches: all batches
    assert (seen["recipe"].imgsz, seen["recipe"].max_batches) == (ablation.AblationRecipe.imgsz, None)
    assert seen["kw"] == {"single_task": False, "task": None, "eval_csv": None, "progress": False,
                          "variants": ["mbla-yolo"], "eval_split": None}
    res = runner.invoke(app, ["ablation", "d.csv", "--out", str(tmp_path), "--set", "nbs"])
    assert res.exit_code == 2 and "FIELD=VALUE" in res.output
