"""ResolvedTraining: the optimizer rule, the derived counts, budgets, resume and older checkpoints."""

import dataclasses

import pytest
import yaml

from sunkit.errors import ModelError
from sunkit.seg.resolved import ResolvedTraining, choose_optimizer, fit_epochs_to_budget, resolve_training
from sunkit.seg.train_config import TrainConfig


def test_choose_optimizer_auto_rule_and_explicit_choice():
    small = TrainConfig(data="x.csv", epochs=10, batch=8)
    assert choose_optimizer(small, 1000, 2) == ("AdamW", round(0.002 * 5 / 6, 6), 0.9, 0.0, 16 * 10)
    big = TrainConfig(data="x.csv", epochs=300, batch=8)
    assert choose_optimizer(big, 3000, 2) == ("SGD", 0.01, 0.9, 0.0, 47 * 300)
    sgd = TrainConfig(data="x.csv", optimizer="SGD", lr0=0.02, momentum=0.95, warmup_bias_lr=0.05)
    assert choose_optimizer(sgd, 10, 1) == ("SGD", 0.02, 0.95, 0.05, None)


def test_resolve_training_counts():
    cfg = TrainConfig(data="x.csv", batch=4, nbs=64, epochs=5, classes=[1], max_batches=3, warmup_epochs=1.0,
                      warmup_min_iters=2)
    res = resolve_training(cfg, n_train=30, val=False)
    assert (res.num_classes, res.classes, res.class_names) == (1, (1,), ("disc_edge",))
    assert (res.n_train, res.batches_per_epoch, res.accumulate, res.warmup_iterations) == (30, 3, 16, 3)
    assert res.weight_decay_scaled == cfg.weight_decay * 4 * 16 / 64
    assert (res.optimizer, res.epochs, res.first_epoch_s, res.val) == ("AdamW", 5, None, False)
    assert resolve_training(cfg.replace(warmup_epochs=0.0), n_train=30, val=False).warmup_iterations == -1


def test_resolve_training_on_resume_keeps_the_previous_choices():
    cfg = TrainConfig(data="x.csv", epochs=50, batch=8)
    first = resolve_training(cfg, n_train=100, val=True, init_weights_sha256="ab" * 32)
    fitted = fit_epochs_to_budget(first, 10.0, 30.0)
    assert (fitted.epochs, fitted.first_epoch_s) == (20, 30.0) and first.epochs == 50
    again = resolve_training(cfg, n_train=100, val=True, previous=fitted)
    assert again == fitted
    assert fit_epochs_to_budget(first, 1e-4, 30.0).epochs == 1
    assert fit_epochs_to_budget(first, 1000.0, 30.0).epochs == 50


def test_resolved_round_trips_through_yaml_and_checkpoints(tmp_path):
    res = resolve_training(TrainConfig(data="x.csv"), n_train=10, val=True)
    back = ResolvedTraining.from_dict(yaml.safe_load(res.to_yaml(tmp_path / "r.yaml").read_text()))
    assert back == res
    assert ResolvedTraining.from_checkpoint({"resolved": res.to_dict(), "config": {}}) == res
    with pytest.raises(dataclasses.FrozenInstanceError):
        res.epochs = 3


def test_resolved_from_an_older_checkpoint():
    cfg = TrainConfig(data="x.csv", epochs=7, time_budget_min=5.0)
    flat = cfg.to_dict()
    flat.update(flat.pop("augment"))
    flat.update(optimizer="AdamW", lr0=0.001667, momentum=0.9, warmup_bias_lr=0.0, val=False, _resolved={
        "optimizer_auto": {"iterations": 7, "chosen": "AdamW"}, "num_classes": 2, "classes": [0, 1],
        "class_names": ["disc_surface", "disc_edge"], "n_train": 4, "batches_per_epoch": 1, "accumulate": 4,
        "weight_decay_scaled": 0.0005, "warmup_iterations": 3, "init_weights_sha256": "cd" * 32,
        "epochs_from_budget": {"budget_min": 5.0, "first_epoch_s": 40.0, "max_epochs": 9, "epochs": 7}})
    res = ResolvedTraining.from_checkpoint({"config": flat})
    assert (res.optimizer, res.lr0, res.momentum, res.warmup_bias_lr, res.auto_iterations) == (
        "AdamW", 0.001667, 0.9, 0.0, 7)
    assert (res.epochs, res.first_epoch_s, res.val, res.classes) == (7, 40.0, False, (0, 1))
    assert res.init_weights_sha256 == "cd" * 32
    del flat["_resolved"]["n_train"]
    with pytest.raises(ModelError, match="n_train"):
        ResolvedTraining.from_checkpoint({"config": flat})
    with pytest.raises(ModelError, match="no resolved training values"):
        ResolvedTraining.from_checkpoint({"config": cfg.to_dict()})
