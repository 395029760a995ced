"""The prototype skip of the edge model: the prototypes also read the stride-4 features."""

import numpy as np
import pytest
import torch

from sunkit.seg.blocks import Proto
from sunkit.seg.model import build_model
from sunkit.seg.train import _with_new_skip


def _pair(seed: int = 0):
    torch.manual_seed(seed)
    plain = build_model("mbla-yolo", num_classes=1).eval()
    skip = build_model("mbla-yolo", num_classes=1, proto_skip=True).eval()
    skip.load_state_dict(_with_new_skip(plain.state_dict(), skip.state_dict()))
    return plain, skip


def test_a_skip_started_from_a_plain_model_gives_its_outputs():
    plain, skip = _pair()
    x = torch.rand(2, 3, 64, 64)
    feats = skip.forward_features(x)
    assert len(feats) == 4 and feats[3].shape[-2:] == (16, 16)  # stride 4, the prototypes' grid
    with torch.no_grad():
        a, b = plain(x), skip(x)
    torch.testing.assert_close(a[0], b[0])
    torch.testing.assert_close(a[1], b[1])
    assert b[1].shape == (2, 32, 16, 16)
    # the skip's tensors are all new, and only they
    new = set(skip.state_dict()) - set(plain.state_dict())
    assert new and all(k.startswith("head.proto.fine") for k in new)


def test_training_moves_the_skip():
    _, skip = _pair()
    skip.train()
    _, _, proto = skip(torch.rand(1, 3, 64, 64))
    proto.square().mean().backward()
    g = skip.head.proto.fine2.weight.grad
    assert g is not None and g.abs().sum() > 0  # zero weights, a non-zero gradient


def test_proto_with_a_skip_needs_the_fine_features():
    p = Proto(16, 8, 4, fine=6)
    assert p(torch.rand(1, 16, 4, 4), torch.rand(1, 6, 8, 8)).shape == (1, 4, 8, 8)
    with pytest.raises(ValueError, match="stride-4"):
        p(torch.rand(1, 16, 4, 4))


def test_a_skip_model_round_trips_through_its_weights_file_and_onnx(tmp_path, monkeypatch):
    from sunkit.seg.predict import load_predictor
    from sunkit.seg.predict_config import PredictConfig
    from sunkit.seg.weights import export_weights, load_weights

    monkeypatch.setenv("SUNKIT_ONNX_CACHE", str(tmp_path / "cache"))
    _, skip = _pair(1)
    with torch.no_grad():
        skip.head.proto.fine2.weight.normal_(0, 0.1)  # a skip that does something
    ck = {"ema": skip.state_dict(),
          "config": {"variant": "mbla-yolo", "imgsz": 64, "classes": [1], "proto_skip": True},
          "epoch": 1, "wall_time_s": 1.0}
    torch.save(ck, tmp_path / "last.pt")
    path = export_weights(tmp_path / "last.pt", tmp_path / "edge.pt")
    model, meta = load_weights(path)
    assert meta["proto_skip"] is True and model.proto_skip
    x = torch.rand(1, 3, 64, 64)
    with torch.no_grad():
        torch.testing.assert_close(model(x)[1], skip(x)[1], rtol=1e-2, atol=1e-2)  # fp16 storage
    fast = load_predictor(path, PredictConfig(backend="onnx", zoom=False))
    ref = load_predictor(path, PredictConfig(backend="torch", zoom=False))
    xa = x.numpy().astype(np.float32)
    np.testing.assert_allclose(fast._forward(xa)[1], ref._forward(xa)[1], rtol=1e-3, atol=1e-3)
