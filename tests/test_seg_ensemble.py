"""sunkit.seg.ensemble: the anchor-wise ensemble averages boxes, scores and mask logits exactly."""

import numpy as np
import pytest
import torch

from sunkit.errors import ModelError
from sunkit.seg.ensemble import EnsembleSeg
from sunkit.seg.model import build_model


def _models(k, seed=0):
    out = []
    for i in range(k):
        torch.manual_seed(seed + i)
        out.append(build_model("mbla-yolo", num_classes=2).eval())
    return out


def _mask_logits(preds, proto, nb):
    """[B, A, h*w]: every anchor's mask logit map."""
    return torch.einsum("bca,bcp->bap", preds[:, nb:], proto.flatten(2))


@torch.inference_mode()
def test_ensemble_is_the_mean_of_its_members_anchor_by_anchor():
    a, b = _models(2)
    x = torch.rand(1, 3, 64, 96)
    (pa, qa), (pb, qb) = a(x), b(x)
    p, q = EnsembleSeg([a, b]).eval()(x)
    nm = qa.shape[1]
    nb = pa.shape[1] - nm
    assert p.shape == (1, nb + 2 * nm, pa.shape[2]) and q.shape == (1, 2 * nm, *qa.shape[2:])
    torch.testing.assert_close(p[:, :nb], (pa[:, :nb] + pb[:, :nb]) / 2)
    want = (_mask_logits(pa, qa, nb) + _mask_logits(pb, qb, nb)) / 2
    torch.testing.assert_close(_mask_logits(p, q, nb), want, rtol=1e-4, atol=1e-4)
    # the members' prototype bases differ: averaging coefficients and prototypes apart would not do
    naive = _mask_logits(torch.cat([(pa[:, :nb] + pb[:, :nb]) / 2, (pa[:, nb:] + pb[:, nb:]) / 2], 1), (qa + qb) / 2, nb)
    assert (naive - want).abs().max() > 0.1 * want.abs().max()


@torch.inference_mode()
def test_ensemble_of_one_model_twice_changes_nothing():
    (m,) = _models(1)
    x = torch.rand(2, 3, 64, 64)
    p0, q0 = m(x)
    p, q = EnsembleSeg([m, m]).eval()(x)
    nb = p0.shape[1] - q0.shape[1]
    torch.testing.assert_close(p[:, :nb], p0[:, :nb])
    torch.testing.assert_close(_mask_logits(p, q, nb), _mask_logits(p0, q0, nb), rtol=1e-4, atol=1e-4)


def test_ensemble_refuses_training_mode_one_member_and_mismatched_members():
    a, b = _models(2)
    with pytest.raises(ModelError, match="at least two"):
        EnsembleSeg([a])
    ens = EnsembleSeg([a, b])
    with pytest.raises(ModelError, match="inference only"):
        ens.train()(torch.rand(1, 3, 64, 64))
    one_class = build_model("mbla-yolo", num_classes=1).eval()
    with pytest.raises(ModelError, match="disagree"):
        EnsembleSeg([a, one_class]).eval()(torch.rand(1, 3, 64, 64))


def _weights_file(path, model, **over):
    from sunkit.seg.weights import save_weights

    meta = dict(variant="mbla-yolo", scale="n", num_classes=2, classes=[0, 1],
                class_names=["disc_surface", "disc_edge"], imgsz=64, epochs=3, train_config={"zoom": 0.8})
    meta.update(over)
    return save_weights(model.state_dict(), path, meta=meta)


@torch.inference_mode()
def test_save_ensemble_round_trips_through_load_weights_and_the_predictor(tmp_path):
    from sunkit.seg.predict import load_predictor
    from sunkit.seg.predict_config import PredictConfig
    from sunkit.seg.weights import load_weights, read_weights_meta, save_ensemble

    a, b = _models(2, seed=5)
    fa, fb = _weights_file(tmp_path / "a.pt", a), _weights_file(tmp_path / "b.pt", b, epochs=7)
    out = save_ensemble([fa, fb], tmp_path / "ens.pt")
    model, meta = load_weights(out)
    assert isinstance(model, EnsembleSeg) and len(model.members) == 2 and not model.training
    assert [m["epochs"] for m in meta["ensemble_members"]] == [3, 7]
    assert "ensemble_states" not in meta and "ensemble_states" not in read_weights_meta(out)
    # float16 storage: the members are the two models to half precision
    x = torch.rand(1, 3, 64, 64)
    ref, _ = EnsembleSeg([load_weights(fa)[0], load_weights(fb)[0]]).eval()(x)
    got, _ = model(x)
    torch.testing.assert_close(got, ref)
    pred = load_predictor(out, PredictConfig(imgsz=64, backend="torch"))
    assert isinstance(pred.model, EnsembleSeg) and pred.config.zoom  # defaults follow the first member
    image = (torch.rand(48, 80, 3) * 255).to(torch.uint8).numpy()
    res = pred.predict(image)
    assert res.masks.shape == (2, 48, 80)
    fast = load_predictor(out, PredictConfig(imgsz=64, backend="onnx"))  # the ensemble exports as one graph
    assert not isinstance(fast.model, EnsembleSeg)
    np.testing.assert_array_equal(fast.predict(image).masks, res.masks)


def test_save_ensemble_refuses_mismatched_or_nested_members_and_oversized_files(tmp_path):
    from sunkit.seg.weights import save_ensemble

    a, b = _models(2)
    fa = _weights_file(tmp_path / "a.pt", a)
    with pytest.raises(ModelError, match="at least two"):
        save_ensemble([fa], tmp_path / "e.pt")
    fb = _weights_file(tmp_path / "b.pt", b, imgsz=96)
    with pytest.raises(ModelError, match="does not match the first member"):
        save_ensemble([fa, fb], tmp_path / "e.pt")
    ens = save_ensemble([fa, fa], tmp_path / "e.pt")
    with pytest.raises(ModelError, match="already an ensemble"):
        save_ensemble([ens, fa], tmp_path / "e2.pt")
    with pytest.raises(ModelError, match="over the 0.5 MiB limit"):
        save_ensemble([fa, fa], tmp_path / "big.pt", max_mb=0.5)
    assert not (tmp_path / "big.pt").exists()


def test_save_average_is_the_parameter_mean_of_its_members_as_one_model(tmp_path):
    from sunkit.seg.weights import load_weights, save_average, save_ensemble

    a, b = _models(2, seed=9)
    fa, fb = _weights_file(tmp_path / "a.pt", a), _weights_file(tmp_path / "b.pt", b, epochs=7)
    out = save_average([fa, fb], tmp_path / "soup.pt")
    model, meta = load_weights(out)
    assert not isinstance(model, EnsembleSeg)
    assert [m["epochs"] for m in meta["averaged_members"]] == [3, 7] and meta["epochs"] == 3
    sa, sb = load_weights(fa)[0].state_dict(), load_weights(fb)[0].state_dict()
    for name, got in model.state_dict().items():
        if got.is_floating_point():  # float16 storage of the float32 mean of the float16 members
            want = ((sa[name].float() + sb[name].float()) / 2).half().float()
            torch.testing.assert_close(got.float(), want)
        else:
            assert torch.equal(got, sa[name])
    with pytest.raises(ModelError, match="at least two"):
        save_average([fa], tmp_path / "s.pt")
    with pytest.raises(ModelError, match="does not match the first member"):
        save_average([fa, _weights_file(tmp_path / "c.pt", b, imgsz=96)], tmp_path / "s.pt")
    with pytest.raises(ModelError, match="already an ensemble"):
        save_average([save_ensemble([fa, fb], tmp_path / "e.pt"), fa], tmp_path / "s.pt")
