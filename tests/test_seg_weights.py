"""sunkit.seg.weights: the shipped paths, and export of a training checkpoint to a weights file."""

import subprocess
import sys

import pytest

from sunkit.errors import DataFileError, ModelError
from sunkit.seg.weights import (
    DEFAULT_EDGE_WEIGHTS,
    DEFAULT_REFINER,
    DEFAULT_WEIGHTS,
    checkpoint_to_weights,
    export_weights,
    read_weights_meta,
)


def test_default_paths_are_the_shipped_files_and_import_without_torch():
    assert DEFAULT_WEIGHTS.name == "mbla-yolo.pt" and DEFAULT_WEIGHTS.parent.name == "weights"
    assert DEFAULT_REFINER.parent == DEFAULT_WEIGHTS.parent
    code = "import sys; from sunkit.seg.weights import DEFAULT_WEIGHTS; assert 'torch' not in sys.modules"
    subprocess.run([sys.executable, "-c", code], check=True)


def _checkpoint():
    torch = pytest.importorskip("torch")
    from sunkit.seg.model import build_model

    torch.manual_seed(0)
    state = build_model("mbla-yolo", num_classes=1).state_dict()
    cfg = {"variant": "mbla-yolo", "imgsz": 64, "classes": [1], "zoom": 0.5}
    return {"ema": state, "config": cfg, "epoch": 3, "wall_time_s": 1.5, "metrics": {"fitness": 0.1}}


def test_checkpoint_to_weights_metadata():
    ck = _checkpoint()
    payload = checkpoint_to_weights(ck)
    assert payload["model_state"] is ck["ema"]
    assert (payload["variant"], payload["num_classes"], payload["classes"], payload["class_names"]) == (
        "mbla-yolo", 1, [1], ["disc_edge"])
    assert (payload["imgsz"], payload["epochs"], payload["wall_time_s"]) == (64, 3, 1.5)
    assert payload["train_config"] is ck["config"] and payload["git_revision"] == "unknown"
    with pytest.raises(DataFileError, match="checkpoint not found"):
        checkpoint_to_weights("/nonexistent/last.pt")


def test_export_weights_round_trips_and_enforces_the_size_limit(tmp_path):
    torch = pytest.importorskip("torch")
    torch.save(_checkpoint(), tmp_path / "last.pt")
    path = export_weights(tmp_path / "last.pt", tmp_path / "w.pt")
    meta = read_weights_meta(path)
    assert meta["classes"] == [1] and meta["epochs"] == 3 and "model_state" not in meta
    with pytest.raises(ModelError, match="over the"):
        export_weights(tmp_path / "last.pt", tmp_path / "big.pt", max_mb=0.01)
    assert not (tmp_path / "big.pt").exists()


@pytest.mark.parametrize("nested", [False, True])
def test_zoom_trained_weights_make_a_two_pass_predictor(tmp_path, nested):
    # a training config keeps its augmentation fields under "augment" (older files: at its top)
    torch = pytest.importorskip("torch")
    from sunkit.seg.predict import load_predictor

    ck = _checkpoint()
    if nested:
        ck["config"] = {"variant": "mbla-yolo", "imgsz": 64, "classes": [1], "augment": {"zoom": 0.5}}
        ck["resolved"] = {"n_train": 4}
    torch.save(ck, tmp_path / "last.pt")
    path = export_weights(tmp_path / "last.pt", tmp_path / "w.pt")
    assert read_weights_meta(path)["train_resolved"] == ({"n_train": 4} if nested else {})
    predictor = load_predictor(path)
    assert predictor.config.zoom is True and list(predictor.config.classes) == [1]


def test_load_predictor_loads_the_edge_model_of_its_config(tmp_path):
    torch = pytest.importorskip("torch")
    from sunkit.seg.model import build_model
    from sunkit.seg.predict import load_predictor
    from sunkit.seg.predict_config import PredictConfig

    torch.save(_checkpoint(), tmp_path / "last.pt")
    edge_path = export_weights(tmp_path / "last.pt", tmp_path / "edge.pt")  # one class: [1]
    main = _checkpoint()
    main["ema"] = build_model("mbla-yolo", num_classes=2).state_dict()
    main["config"] = {"variant": "mbla-yolo", "imgsz": 64, "classes": [0, 1], "zoom": 0.5}
    torch.save(main, tmp_path / "main_last.pt")
    main_path = export_weights(tmp_path / "main_last.pt", tmp_path / "main.pt")
    with_edge = load_predictor(main_path, PredictConfig(edge_weights=edge_path))
    assert with_edge.edge is not None and with_edge.edge.config.classes == (1,)
    assert with_edge.edge.config.zoom is False and with_edge.config.edge_weights == str(edge_path)
    assert with_edge.edge.config.mask_threshold == with_edge.config.mask_threshold
    without = load_predictor(main_path, PredictConfig(edge_weights=None))
    assert without.edge is None and without.config.edge_weights is None
    auto = load_predictor(main_path)  # "auto": the shipped edge model, absent here
    assert (auto.edge is not None) == DEFAULT_EDGE_WEIGHTS.is_file()
