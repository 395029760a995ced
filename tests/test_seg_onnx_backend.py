"""sunkit.seg.onnx_backend: the ONNX Runtime backend computes the torch model's outputs, any batch and
size, and exports a weights file once."""

import subprocess
import sys

import numpy as np
import pytest
import torch

import sunkit.seg.onnx_backend as ob
from sunkit.errors import ModelError, ValidationError
from sunkit.seg.model import build_model
from sunkit.seg.predict_config import PredictConfig


@pytest.fixture(scope="module")
def model():
    torch.manual_seed(3)
    m = build_model("mbla-yolo", num_classes=2)
    with torch.no_grad():  # non-trivial BatchNorm statistics, so that folding them is tested
        for mod in m.modules():
            if isinstance(mod, torch.nn.BatchNorm2d):
                mod.running_mean.uniform_(-0.2, 0.2)
                mod.running_var.uniform_(0.5, 2.0)
    return m.eval()


@pytest.fixture()
def weights_file(tmp_path):
    w = tmp_path / "w.pt"
    w.write_bytes(b"stands in for a weights file: only its hash names the export")
    return w


@torch.inference_mode()
def test_onnx_model_matches_torch_at_any_batch_and_size(model, weights_file, tmp_path, monkeypatch):
    monkeypatch.setenv("SUNKIT_ONNX_CACHE", str(tmp_path / "cache"))
    fast = ob.onnx_model_for(weights_file, model, threads=1)
    assert fast.path.parent == tmp_path / "cache" and fast.path.is_file()
    for shape in [(1, 3, 64, 64), (2, 3, 64, 96), (1, 3, 96, 64)]:
        x = torch.rand(shape)
        ref = model(x)
        got = fast(x.numpy())  # arrays in, arrays out: the predictor's ONNX path has no torch
        assert all(isinstance(t, np.ndarray) and t.dtype == np.float32 for t in got)
        assert [tuple(t.shape) for t in got] == [tuple(t.shape) for t in ref]
        np.testing.assert_allclose(got[0], ref[0].numpy(), atol=2e-3, rtol=1e-4)  # boxes in px
        np.testing.assert_allclose(got[1], ref[1].numpy(), atol=1e-4)


def test_the_export_is_cached_by_the_weights_hash(model, weights_file, tmp_path, monkeypatch):
    monkeypatch.setenv("SUNKIT_ONNX_CACHE", str(tmp_path / "cache"))
    calls = []
    real = ob.export_inference_onnx
    monkeypatch.setattr(ob, "export_inference_onnx", lambda m, p: calls.append(p) or real(m, p))
    first = ob.onnx_model_for(weights_file, model).path
    again = ob.onnx_model_for(weights_file, model).path
    assert first == again and len(calls) == 1  # exported once
    weights_file.write_bytes(b"other weights")
    assert ob.onnx_model_for(weights_file, model).path != first and len(calls) == 2
    assert not list((tmp_path / "cache").glob("*.part"))  # written under a temporary name, then renamed


def test_cache_beside_the_weights_by_default(weights_file, monkeypatch):
    monkeypatch.delenv("SUNKIT_ONNX_CACHE", raising=False)
    assert ob.onnx_cache_dir(weights_file) == weights_file.parent / ".onnx-cache"


def test_onnx_backend_is_cpu_only_and_the_config_checks_the_name(model, weights_file, tmp_path, monkeypatch):
    monkeypatch.setenv("SUNKIT_ONNX_CACHE", str(tmp_path / "cache"))
    fast = ob.onnx_model_for(weights_file, model)
    with pytest.raises(ModelError, match="CPU only"):
        fast.to("cuda")
    with pytest.raises(ValidationError, match="backend"):
        PredictConfig(backend="tensorrt")
    bad = tmp_path / "bad.onnx"
    bad.write_bytes(b"not a graph")
    with pytest.raises(ModelError, match="bad.onnx"):
        ob.OnnxSegModel(bad)


def test_the_settings_stored_beside_the_export_load_it_without_the_weights(model, weights_file, tmp_path, monkeypatch):
    monkeypatch.setenv("SUNKIT_ONNX_CACHE", str(tmp_path / "cache"))
    assert ob.cached_onnx_model(weights_file) is None  # nothing cached yet
    ob.onnx_model_for(weights_file, model)  # no settings given: the export alone is not enough
    assert ob.cached_onnx_model(weights_file) is None
    info = {"imgsz": 320, "classes": [1], "zoom": False}
    ob.onnx_model_for(weights_file, model, info=info)
    got, stored = ob.cached_onnx_model(weights_file, threads=1)
    assert isinstance(got, ob.OnnxSegModel) and got.threads == 1
    assert {k: stored[k] for k in info} == info and stored["format"] == ob.EXPORT_FORMAT
    json_file = got.path.with_suffix(".json")
    json_file.write_text("{not json")
    assert ob.cached_onnx_model(weights_file) is None  # an unreadable settings file: export again


def test_a_cached_onnx_predictor_loads_and_predicts_without_torch(tmp_path, monkeypatch):
    """In a fresh process, with the shipped weights' export cached: load_predictor(backend="onnx") and a
    prediction never import torch (the start-up of a run)."""
    from sunkit.seg.predict import load_predictor

    monkeypatch.setenv("SUNKIT_ONNX_CACHE", str(tmp_path / "cache"))
    load_predictor(config=PredictConfig(backend="onnx"))  # exports both shipped models, with torch
    code = (
        "import sys, numpy as np\n"
        "from sunkit.seg.predict import load_predictor\n"
        "from sunkit.seg.predict_config import PredictConfig\n"
        "p = load_predictor(config=PredictConfig(backend='onnx'))\n"
        "p.predict(np.full((240, 320, 3), 90, np.uint8), view='side')\n"
        "assert p.edge is not None\n"
        "print('torch' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False", out.stderr


def test_intra_op_threads_blocks_nest_and_restore():
    from sunkit.seg.threads import default_intra_op_threads, intra_op_threads

    before = torch.get_num_threads()
    with intra_op_threads(1) as n:
        assert n == 1 and default_intra_op_threads() == 1 and torch.get_num_threads() == 1
        with intra_op_threads(None) as m:  # reads, sets nothing
            assert m == 1
        with intra_op_threads(2):
            assert default_intra_op_threads() == 2
        assert default_intra_op_threads() == 1
    assert torch.get_num_threads() == before
