"""The ablation command: table layout, per-task routing, complexity columns, the paper's numbers."""

import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import sunkit.seg.ablation as ablation
from sunkit.seg.ablation import PAPER_TABLE, AblationRecipe, run_ablation
from sunkit.seg.complexity import model_info

sys.path.insert(0, str(Path(__file__).parent))
from seg_scenes import write_scene_set  # noqa: E402


@pytest.mark.slow
def test_run_ablation_combined_tiny_recipe_trains_and_scores(tmp_path):
    csv = write_scene_set(tmp_path / "d", n=3, splits=["train", "train", "val"])
    recipe = AblationRecipe(epochs=1, imgsz=64, batch=2, max_batches=1)
    df = run_ablation(csv, tmp_path / "abl", recipe=recipe, variants=["yolo11n-seg-ladh"], single_task=False,
                      true_gflops=False, progress=False)
    assert (tmp_path / "abl" / "yolo11n-seg-ladh" / "both" / "last.pt").is_file()
    row = pd.read_csv(tmp_path / "abl" / "ablation.csv").iloc[0]
    assert row["variant"] == "yolo11n-seg-ladh" and len(df) == 1
    for k in ("surface_P", "surface_R", "surface_map50", "edge_P", "edge_R", "edge_map50"):
        assert 0.0 <= row[k] <= 1.0 and np.isfinite(row[k])
    assert row["params_M"] == round(model_info("yolo11n-seg-ladh", num_classes=2)["params_fused"] / 1e6, 4)
    assert row["paper_edge_map50"] == PAPER_TABLE["yolo11n-seg-ladh"]["edge_map50"]
    assert row["epochs"] == 1 and not row["single_task"]


def test_run_ablation_single_task_routes_each_class_to_its_model(tmp_path, monkeypatch):
    calls = []

    def fake(recipe, *, data, eval_csv, eval_split, variant, out, classes, progress):
        calls.append((variant, classes))
        c = classes[0]
        name = ("disc_surface", "disc_edge")[c]
        # each single-task model only reports its own class
        return {f"mask_P_{name}": 0.1 + c, f"mask_R_{name}": 0.2 + c, f"mask_map50_{name}": 0.3 + c}, {
            "checkpoint": out, "wall_s": 1.0, "epochs": 3}

    monkeypatch.setattr(ablation, "_train_and_score", fake)
    df = run_ablation(tmp_path / "none.csv", tmp_path / "abl", variants=["yolo11n-seg"], true_gflops=False,
                      progress=False)
    assert "gflops_true" not in df.columns
    assert calls == [("yolo11n-seg", [0]), ("yolo11n-seg", [1])]
    row = df.iloc[0]
    assert (row["surface_P"], row["surface_map50"]) == (0.1, 0.3)
    assert (row["edge_P"], row["edge_map50"]) == (1.1, 1.3)
    # single-class models: 2,834,763 fused parameters, 10.201 GFLOPs (the reference model's counts)
    assert row["params_M"] == 2.834763 and row["gflops"] == pytest.approx(10.201, abs=5e-4)
    assert row["train_wall_s"] == 2.0 and row["paper_surface_map50"] == 0.971


def test_run_ablation_one_task_trains_only_that_task(tmp_path, monkeypatch):
    calls = []

    def fake(recipe, *, data, eval_csv, eval_split, variant, out, classes, progress):
        calls.append((variant, classes, Path(out).name))
        return {"mask_P_disc_edge": 0.5, "mask_R_disc_edge": 0.6, "mask_map50_disc_edge": 0.7}, {
            "checkpoint": out, "wall_s": 1.0, "epochs": 2}

    monkeypatch.setattr(ablation, "_train_and_score", fake)
    df = run_ablation(tmp_path / "none.csv", tmp_path / "abl", variants=["mbla-yolo", "yolo11n-seg"],
                      task="disc_edge", true_gflops=False, progress=False)
    assert calls == [("mbla-yolo", [1], "disc_edge"), ("yolo11n-seg", [1], "disc_edge")]
    assert df["edge_map50"].tolist() == [0.7, 0.7] and df["surface_map50"].isna().all()
    assert "task: disc_edge" in (tmp_path / "abl" / "recipe.yaml").read_text()
    with pytest.raises(ablation.ValidationError, match="task"):
        run_ablation(tmp_path / "none.csv", tmp_path / "abl", task="disc_edge", single_task=False, progress=False)
    with pytest.raises(ablation.ValidationError, match="task"):
        run_ablation(tmp_path / "none.csv", tmp_path / "abl", task="petals", progress=False)


def test_ablation_recipe_overrides_reach_the_train_config():
    recipe = AblationRecipe(epochs=3, overrides={"nbs": 8, "zoom": 0.5, "lr0": 0.001})
    cfg = recipe.train_config(data="d.csv", variant="mbla-yolo", out="o", classes=[1], progress=False)
    assert (cfg.nbs, cfg.augment.zoom, cfg.lr0, cfg.epochs, cfg.classes) == (8, 0.5, 0.001, 3, (1,))
    with pytest.raises(ablation.ValidationError, match="unknown field"):
        AblationRecipe(overrides={"nbz": 8}).train_config(data="d.csv", variant="mbla-yolo", out="o", classes=None,
                                                          progress=False)


def test_committed_ablation_table_has_the_columns_notebook_02_shows():
    table = pd.read_csv(Path(__file__).resolve().parents[1] / "benchmarks" / "results" / "ablation.csv")
    cols = ["variant", "epochs", "imgsz"] + [f"{p}{k}" for k in ("surface_P", "surface_R", "surface_map50", "edge_P",
                                                                 "edge_R", "edge_map50") for p in ("", "paper_")]
    assert set(cols) <= set(table.columns)
    assert table["variant"].tolist() == list(ablation.ABLATION_VARIANTS)
    for v, row in table.set_index("variant").iterrows():
        assert row["paper_edge_map50"] == PAPER_TABLE[v]["edge_map50"]
