"""Trainer: overfitting one batch, a one-epoch smoke run, resume equivalence, errors, export."""

import time

import pytest
import torch
import yaml
from seg_train_helpers import legacy_checkpoint, make_dataset

from sunkit.errors import ModelError, ValidationError
from sunkit.seg.augment import AugmentConfig
from sunkit.seg.data import SegDataset, collate
from sunkit.seg.loss import SegmentationLoss
from sunkit.seg.model import build_model
from sunkit.seg.train import train
from sunkit.seg.train_config import TrainConfig
from sunkit.seg.weights import export_weights, load_weights


@pytest.fixture(scope="module")
def samples(tmp_path_factory):
    return make_dataset(tmp_path_factory.mktemp("segtrain"), n=6, n_val=2)


def _cfg(samples, out, **kw):
    base = dict(
        data=str(samples),
        imgsz=64,
        epochs=1,
        batch=4,
        workers=0,
        out=str(out),
        threads=1,
        progress=False,
        val=False,
        warmup_min_iters=2,
    )
    base.update(kw)
    return TrainConfig(**base)


def test_overfit_one_batch_loss_halves_in_30_steps(samples):
    torch.manual_seed(0)
    ds = SegDataset(samples, imgsz=64, augment=False)
    batch = collate([ds[i] for i in range(4)])
    model = build_model("mbla-yolo", num_classes=2).train()
    crit = SegmentationLoss.from_model(model)
    opt = torch.optim.AdamW([p for p in model.parameters() if p.requires_grad], lr=2e-3)
    x = batch["img"].float() / 255
    losses = []
    for _ in range(30):
        loss, _ = crit(model(x), batch)
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(loss.item())
    assert min(losses[-3:]) <= 0.5 * losses[0]


def test_train_one_epoch_smoke_writes_checkpoint_and_log(samples, tmp_path):
    t0 = time.perf_counter()
    best = train(_cfg(samples, tmp_path / "run", val=True))
    assert time.perf_counter() - t0 < 60
    ckpt = torch.load(tmp_path / "run" / "last.pt", weights_only=True)
    # the config stays as given; what `auto` chose is in the resolved record beside it
    assert ckpt["epoch"] == 1 and ckpt["resolved"]["optimizer"] == "AdamW" and ckpt["config"]["optimizer"] == "auto"
    assert {"sunkit_version", "git_revision", "ema", "optimizer", "config", "resolved"} <= set(ckpt)
    assert TrainConfig.from_yaml(tmp_path / "run" / "config.yaml") == _cfg(samples, tmp_path / "run", val=True)
    assert yaml.safe_load((tmp_path / "run" / "resolved.yaml").read_text()) == ckpt["resolved"]
    log = (tmp_path / "run" / "results.csv").read_text().splitlines()
    assert len(log) == 2 and "val/mask_map50" in log[0] and "train/seg_loss" in log[0]
    assert best.name in ("best.pt", "last.pt")


def test_train_resume_reaches_the_uninterrupted_state(samples, tmp_path):
    train(_cfg(samples, tmp_path / "full", epochs=2, close_mosaic=1))
    train(_cfg(samples, tmp_path / "cut", epochs=2, close_mosaic=1), stop_after_epochs=1)
    assert torch.load(tmp_path / "cut" / "last.pt", weights_only=True)["epoch"] == 1
    train(_cfg(samples, tmp_path / "cut", epochs=2, close_mosaic=1, resume=True))
    a = torch.load(tmp_path / "full" / "last.pt", weights_only=True)
    b = torch.load(tmp_path / "cut" / "last.pt", weights_only=True)
    assert b["epoch"] == 2
    for key in ("model", "ema"):
        for name, t in a[key].items():
            assert torch.allclose(t.float(), b[key][name].float(), atol=1e-6), (key, name)


def _flat_state(ckpt: dict) -> dict:
    """Every tensor of a checkpoint's model, EMA and optimizer state, by a dotted name."""
    out = {f"model.{k}": t for k, t in ckpt["model"].items()} | {f"ema.{k}": t for k, t in ckpt["ema"].items()}
    for i, state in ckpt["optimizer"]["state"].items():
        out |= {f"optimizer.{i}.{k}": t for k, t in state.items() if isinstance(t, torch.Tensor)}
    return out


def _assert_same_state(a: dict, b: dict) -> None:
    """The same weights, EMA and optimizer state, bit for bit."""
    sa, sb = _flat_state(a), _flat_state(b)
    assert sa.keys() == sb.keys()
    for name, t in sa.items():
        assert torch.equal(t, sb[name]), name
    assert a["ema_updates"] == b["ema_updates"] and torch.equal(a["torch_rng"], b["torch_rng"])


def test_train_resume_of_a_legacy_checkpoint_reaches_the_uninterrupted_state(samples, tmp_path):
    # checkpoints of older code keep a flat config with the resolved values written into it
    # (`_resolved`, optimizer and epochs); resuming one gives the same weights, bit for bit
    train(_cfg(samples, tmp_path / "full", epochs=2, close_mosaic=1))
    train(_cfg(samples, tmp_path / "cut", epochs=2, close_mosaic=1), stop_after_epochs=1)
    last = tmp_path / "cut" / "last.pt"
    old = legacy_checkpoint(torch.load(last, weights_only=True))
    assert "resolved" not in old and "_resolved" in old["config"] and "augment" not in old["config"]
    torch.save(old, last)
    # the call's config only contributes device, workers, threads and progress on resume
    train(TrainConfig(data="elsewhere.csv", out=str(tmp_path / "cut"), resume=True, workers=0, threads=1,
                      progress=False))
    a = torch.load(tmp_path / "full" / "last.pt", weights_only=True)
    b = torch.load(last, weights_only=True)
    assert b["epoch"] == 2 and b["resolved"] == a["resolved"]
    # the older config had the resolved optimizer written into it; it is kept as it was
    written = {k: a["resolved"][k] for k in ("optimizer", "lr0", "momentum", "warmup_bias_lr")}
    assert b["config"] == a["config"] | written | {"resume": True, "out": str(tmp_path / "cut")}
    _assert_same_state(a, b)


def test_train_resume_keeps_the_resolved_epoch_count(samples, tmp_path):
    # a run whose time budget fixed 2 of at most 3 epochs: the config keeps 3, the resolved record 2,
    # and a resumed run follows the record (the first epoch is the same under a 2- or 3-epoch schedule)
    train(_cfg(samples, tmp_path / "full", epochs=2, close_mosaic=1))
    train(_cfg(samples, tmp_path / "cut", epochs=3, close_mosaic=1, time_budget_min=1000.0), stop_after_epochs=1)
    last = tmp_path / "cut" / "last.pt"
    ckpt = torch.load(last, weights_only=True)
    assert ckpt["resolved"]["epochs"] == 3 and ckpt["resolved"]["first_epoch_s"] > 0
    ckpt["resolved"]["epochs"] = 2
    torch.save(ckpt, last)
    train(_cfg(samples, tmp_path / "cut", resume=True))
    a = torch.load(tmp_path / "full" / "last.pt", weights_only=True)
    b = torch.load(last, weights_only=True)
    assert b["epoch"] == 2 and b["config"]["epochs"] == 3
    assert b["resolved"]["epochs"] == 2 and b["resolved"]["first_epoch_s"] == ckpt["resolved"]["first_epoch_s"]
    _assert_same_state(a, b)


def test_train_time_budget_fixes_the_epochs_in_the_resolved_record(samples, tmp_path):
    train(_cfg(samples, tmp_path / "budget", epochs=3, time_budget_min=1e-4))  # far too short: 1 epoch
    c = torch.load(tmp_path / "budget" / "last.pt", weights_only=True)
    assert c["epoch"] == 1 and c["config"]["epochs"] == 3 and c["config"]["time_budget_min"] == 1e-4
    assert c["resolved"]["epochs"] == 1 and c["resolved"]["first_epoch_s"] > 0
    assert TrainConfig.from_yaml(tmp_path / "budget" / "config.yaml").epochs == 3
    assert yaml.safe_load((tmp_path / "budget" / "resolved.yaml").read_text())["epochs"] == 1


def test_export_of_a_zoom_run_records_its_augmentation(samples, tmp_path):
    train(_cfg(samples, tmp_path / "run", augment=AugmentConfig(zoom=0.5)))
    path = export_weights(tmp_path / "run" / "last.pt", tmp_path / "w.pt")
    _, meta = load_weights(path)
    assert TrainConfig.from_dict(meta["train_config"]).augment.zoom == 0.5


def test_train_resume_without_checkpoint_raises(samples, tmp_path):
    with pytest.raises(ModelError, match="no checkpoint"):
        train(_cfg(samples, tmp_path / "empty", resume=True))


def test_train_non_finite_loss_raises_model_error(samples, tmp_path, monkeypatch):
    def nan_loss(self, preds, batch):
        return preds[2].sum() * float("nan"), torch.full((4,), float("nan"))

    monkeypatch.setattr(SegmentationLoss, "__call__", nan_loss)
    with pytest.raises(ModelError, match="non-finite training loss"):
        train(_cfg(samples, tmp_path / "nan"))


def test_export_weights_is_fp16_and_loads(samples, tmp_path):
    train(_cfg(samples, tmp_path / "run", classes=[1]))
    path = export_weights(tmp_path / "run" / "last.pt", tmp_path / "w.pt")
    payload = torch.load(path, weights_only=True)
    assert all(v.dtype == torch.float16 for v in payload["model_state"].values() if v.is_floating_point())
    assert path.stat().st_size < 12 * 2**20
    model, meta = load_weights(path)
    assert not model.training and model.num_classes == 1
    assert meta["classes"] == [1] and meta["class_names"] == ["disc_edge"] and meta["epochs"] == 1
    preds, proto = model(torch.zeros(1, 3, 64, 64))
    assert preds.shape[1] == 4 + 1 + 32


def test_train_init_weights_starts_from_the_given_weights(samples, tmp_path):
    from sunkit.seg.weights import load_weights

    train(_cfg(samples, tmp_path / "a"))
    init, _ = load_weights(tmp_path / "a" / "last.pt")
    # lr 0: the optimiser cannot move the parameters, so the run ends where it started
    train(_cfg(samples, tmp_path / "b", init_weights=str(tmp_path / "a" / "last.pt"), optimizer="AdamW",
               lr0=0.0, warmup_epochs=0.0))
    ckpt = torch.load(tmp_path / "b" / "last.pt", weights_only=True)
    assert len(ckpt["resolved"]["init_weights_sha256"]) == 64
    start = dict(init.named_parameters())
    for name, t in ckpt["model"].items():
        if name in start:
            assert torch.allclose(t.float(), start[name].float(), atol=1e-3), name


def test_train_init_weights_of_another_variant_raises(samples, tmp_path):
    from sunkit.errors import ModelError

    train(_cfg(samples, tmp_path / "a"))
    with pytest.raises(ModelError, match="init weights are mbla-yolo"):
        train(_cfg(samples, tmp_path / "b", variant="yolo11n-seg", init_weights=str(tmp_path / "a" / "last.pt")))


def test_train_init_weights_from_an_ensemble_raises(samples, tmp_path):
    from sunkit.errors import ModelError
    from sunkit.seg.weights import save_ensemble

    train(_cfg(samples, tmp_path / "a"))
    ens = save_ensemble([tmp_path / "a" / "last.pt", tmp_path / "a" / "last.pt"], tmp_path / "ens.pt")
    with pytest.raises(ModelError, match="an ensemble cannot initialise a training run"):
        train(_cfg(samples, tmp_path / "b", init_weights=str(ens)))


def test_save_period_exports_the_ema_snapshots_that_average_into_one_model(samples, tmp_path):
    from sunkit.seg.weights import read_weights_meta, save_average

    train(_cfg(samples, tmp_path / "run", epochs=4, save_period=2, max_batches=1))
    snaps = sorted((tmp_path / "run").glob("epoch*.pt"))
    assert [p.name for p in snaps] == ["epoch002.pt", "epoch004.pt"]
    assert [read_weights_meta(p)["epochs"] for p in snaps] == [2, 4]
    # the last snapshot is the last checkpoint's EMA, as its export
    last, _ = load_weights(export_weights(tmp_path / "run" / "last.pt", tmp_path / "last.pt"))
    snap, _ = load_weights(snaps[-1])
    for a, b in zip(last.state_dict().values(), snap.state_dict().values(), strict=True):
        torch.testing.assert_close(a, b)
    avg, _ = load_weights(save_average(snaps, tmp_path / "swa.pt"))
    assert avg.num_classes == 2
    with pytest.raises(ValidationError, match="save_period"):
        _cfg(samples, tmp_path / "x", save_period=0).validate()
