"""Trainer: overfitting one batch, a one-epoch smoke run, resume equivalence, errors, export."""

import time

import pytest
import torch
from seg_train_helpers import make_dataset

from sunkit.errors import ModelError, ValidationError
from sunkit.seg.data import SegDataset, collate
from sunkit.seg.loss import SegmentationLoss
from sunkit.seg.model import build_model
from sunkit.seg.train import TrainConfig, export_weights, train
from sunkit.seg.weights import load_weights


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


def test_train_config_yaml_round_trip(tmp_path):
    cfg = TrainConfig(data="x.csv", epochs=7, classes=[1], cos_lr=True)
    back = TrainConfig.from_yaml(cfg.to_yaml(tmp_path / "c.yaml"))
    assert back == cfg


def test_train_config_unknown_field_raises():
    with pytest.raises(ValidationError, match="unknown field"):
        TrainConfig.from_dict({"data": "x.csv", "epoch": 3})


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
    assert ckpt["epoch"] == 1 and ckpt["config"]["optimizer"] == "AdamW"
    assert {"sunkit_version", "git_revision", "ema", "optimizer"} <= set(ckpt)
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


def test_train_config_replace_validates_the_new_value():
    cfg = TrainConfig(data="x.csv")
    assert cfg.replace(epochs=3).epochs == 3 and cfg.epochs == 100
    with pytest.raises(ValidationError, match="imgsz"):
        cfg.replace(imgsz=100)
    with pytest.raises(ValidationError, match="field blur expected a probability"):
        cfg.replace(blur=1.5)
    with pytest.raises(ValidationError, match="field noise expected a number >= 0"):
        cfg.replace(noise=-1.0)


def test_train_init_weights_starts_from_the_given_weights(samples, tmp_path):
    from sunkit.seg.weights import load_weights

    train(_cfg(samples, tmp_path / "a"))
    init, _ = load_weights(tmp_path / "a" / "last.pt")
    # lr 0: the optimiser cannot move the parameters, so the run ends where it started
    train(_cfg(samples, tmp_path / "b", init_weights=str(tmp_path / "a" / "last.pt"), optimizer="AdamW",
               lr0=0.0, warmup_epochs=0.0))
    ckpt = torch.load(tmp_path / "b" / "last.pt", weights_only=True)
    assert len(ckpt["config"]["_resolved"]["init_weights_sha256"]) == 64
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


def test_shipped_recipes_are_valid_and_chain_their_stages():
    from pathlib import Path

    root = Path(__file__).resolve().parents[1] / "sunkit" / "weights"
    stage1 = TrainConfig.from_yaml(root / "mbla-yolo.stage1.train.yaml")
    stage2 = TrainConfig.from_yaml(root / "mbla-yolo.train.yaml")
    stage3 = TrainConfig.from_yaml(root / "mbla-yolo.stage3.train.yaml")
    stage5 = TrainConfig.from_yaml(root / "mbla-yolo.stage5.train.yaml")
    stage6 = TrainConfig.from_yaml(root / "mbla-yolo.stage6b.train.yaml")
    assert stage1.init_weights is None
    # each stage starts from the previous stage's export, as `make weights` writes them
    assert stage2.init_weights == "runs/train_mbla/mbla-yolo-stage1.pt"
    assert stage3.init_weights == "runs/train_zoom/mbla-yolo-stage2.pt"
    assert stage5.init_weights == f"{stage3.out}/mbla-yolo-stage3.pt"
    assert stage6.init_weights == f"{stage5.out}/mbla-yolo-stage5.pt"
    make = (root.parents[1] / "Makefile").read_text()
    assert "export_weights('runs/train_zoom/last.pt', 'runs/train_zoom/mbla-yolo-stage2.pt')" in make
    assert f"export_weights('{stage3.out}/last.pt', '{stage5.init_weights}')" in make
    assert f"export_weights('{stage5.out}/last.pt', '{stage6.init_weights}')" in make
    assert f"export_weights('{stage6.out}/last.pt', 'sunkit/weights/mbla-yolo.pt')" in make
    # the stages run in this order, each written before the next one reads it
    order = [make.index(f"--config sunkit/weights/mbla-yolo.{n}.yaml") for n in
             ("stage1.train", "train", "stage3.train", "stage5.train", "stage6b.train")]
    assert order == sorted(order)
    assert len({stage2.out, stage3.out, stage5.out, stage6.out}) == 4
    assert all(s.zoom > 0 and s.time_budget_min is None for s in (stage3, stage5, stage6)) and stage2.zoom > 0
