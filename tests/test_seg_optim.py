"""Optimizer groups, learning-rate schedule and warm-up of the training loop."""

import pytest
import torch
from torch import nn

from sunkit.seg.ema import ModelEMA
from sunkit.seg.optim import build_optimizer, lr_schedule, optimizer_step, warm_up


def _model():
    return nn.Sequential(nn.Conv2d(3, 4, 3), nn.BatchNorm2d(4), nn.Conv2d(4, 2, 1))


def test_build_optimizer_three_groups():
    model = _model()
    opt = build_optimizer(model, name="AdamW", lr0=0.01, momentum=0.9, weight_decay=0.05)
    biases, decayed, norms = (g["params"] for g in opt.param_groups)
    assert len(biases) == 3 and len(decayed) == 2 and len(norms) == 1
    assert [g["weight_decay"] for g in opt.param_groups] == [0.0, 0.05, 0.0]
    assert all(g["initial_lr"] == 0.01 for g in opt.param_groups) and opt.param_groups[0]["betas"] == (0.9, 0.999)
    sgd = build_optimizer(model, name="SGD", lr0=0.01, momentum=0.9, weight_decay=0.05)
    assert isinstance(sgd, torch.optim.SGD) and sgd.param_groups[0]["nesterov"]


def test_lr_schedule_ends():
    for cos in (False, True):
        lf = lr_schedule(epochs=10, lrf=0.01, cos_lr=cos)
        assert lf(0) == pytest.approx(1.0) and lf(10) == pytest.approx(0.01)


def test_warm_up_ramps_lr_momentum_and_accumulation():
    opt = build_optimizer(_model(), name="SGD", lr0=0.01, momentum=0.937, weight_decay=0.0)
    assert warm_up(opt, 0, warmup_iterations=10, lr_factor=1.0, warmup_bias_lr=0.1, warmup_momentum=0.8,
                   momentum=0.937, nbs=64, batch=16) == 1
    assert [g["lr"] for g in opt.param_groups] == [0.1, 0.0, 0.0]
    assert all(g["momentum"] == 0.8 for g in opt.param_groups)
    assert warm_up(opt, 10, warmup_iterations=10, lr_factor=0.5, warmup_bias_lr=0.1, warmup_momentum=0.8,
                   momentum=0.937, nbs=64, batch=16) == 4
    assert [g["lr"] for g in opt.param_groups] == [0.005] * 3 and opt.param_groups[1]["momentum"] == 0.937


def test_optimizer_step_clips_steps_and_updates_the_ema():
    model = _model()
    opt = build_optimizer(model, name="SGD", lr0=0.1, momentum=0.9, weight_decay=0.0)
    ema = ModelEMA(model)
    scaler = torch.amp.GradScaler("cuda", enabled=False)
    before = [p.detach().clone() for p in model.parameters()]
    (model(torch.rand(1, 3, 8, 8)).sum() * 1e6).backward()
    optimizer_step(model, opt, scaler, ema)
    step = torch.cat([(p.detach() - b).flatten() for p, b in zip(model.parameters(), before, strict=True)])
    # the gradient norm is clipped at 10; a first Nesterov step moves lr * (1 + momentum) * gradient
    assert 0 < step.norm() <= 0.1 * 1.9 * 10.0 + 1e-5
    assert all(p.grad is None for p in model.parameters()) and ema.updates == 1
