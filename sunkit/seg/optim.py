"""Optimizer, learning-rate schedule and warm-up of the training loop (the reference recipe).

Three parameter groups (biases without decay, conv / linear weights with decay, norm weights
without decay); a linear or cosine decay of the learning rate per epoch; a warm-up that ramps the
learning rates, the momentum and the gradient accumulation per iteration; and the optimizer step
(unscale, clip the gradient norm at 10, step, EMA update).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import torch
from torch import nn

from sunkit.seg.ema import ModelEMA

__all__ = ["build_optimizer", "lr_schedule", "warm_up", "optimizer_step"]


def build_optimizer(
    model: nn.Module, *, name: str, lr0: float, momentum: float, weight_decay: float
) -> torch.optim.Optimizer:
    """The optimizer over three parameter groups: 0 biases (no decay), 1 conv / linear weights
    (``weight_decay``), 2 norm weights (no decay).

    Parameters
    ----------
    model : torch.nn.Module
        Its parameters with ``requires_grad`` are optimized.
    name : str
        ``AdamW`` (betas ``(momentum, 0.999)``) or ``SGD`` (Nesterov).
    lr0, momentum, weight_decay : float
        Initial learning rate (also every group's ``initial_lr``), momentum / beta1, and the decay
        of group 1.
    """
    norm_types = tuple(v for k, v in nn.__dict__.items() if "Norm" in k and isinstance(v, type))
    g_bias, g_decay, g_norm = [], [], []
    for mod_name, mod in model.named_modules():
        for p_name, p in mod.named_parameters(recurse=False):
            if not p.requires_grad:
                continue
            full = f"{mod_name}.{p_name}" if mod_name else p_name
            if "bias" in full:
                g_bias.append(p)
            elif isinstance(mod, norm_types):
                g_norm.append(p)
            else:
                g_decay.append(p)
    if name == "AdamW":
        opt = torch.optim.AdamW(g_bias, lr=lr0, betas=(momentum, 0.999), weight_decay=0.0)
    else:
        opt = torch.optim.SGD(g_bias, lr=lr0, momentum=momentum, nesterov=True)
    opt.add_param_group({"params": g_decay, "weight_decay": weight_decay})
    opt.add_param_group({"params": g_norm, "weight_decay": 0.0})
    for g in opt.param_groups:
        g["initial_lr"] = lr0
    return opt


def lr_schedule(*, epochs: int, lrf: float, cos_lr: bool) -> Callable[[float], float]:
    """Learning-rate factor of an epoch: from 1 at epoch 0 to ``lrf`` at ``epochs``, linear or cosine."""
    if cos_lr:
        return lambda e: ((1 - math.cos(e * math.pi / epochs)) / 2) * (lrf - 1) + 1
    return lambda e: (1 - e / epochs) * (1.0 - lrf) + lrf


def warm_up(
    optimizer: torch.optim.Optimizer,
    ni: int,
    *,
    warmup_iterations: int,
    lr_factor: float,
    warmup_bias_lr: float,
    warmup_momentum: float,
    momentum: float,
    nbs: int,
    batch: int,
) -> int:
    """Set the learning rates and momentum of warm-up iteration ``ni``; returns its accumulation.

    Over ``[0, warmup_iterations]`` the bias group's learning rate falls from ``warmup_bias_lr``
    and the others rise from 0 to ``initial_lr * lr_factor``, the momentum rises from
    ``warmup_momentum`` to ``momentum`` and the number of batches accumulated per step from 1 to
    ``nbs / batch`` (rounded).
    """
    xi = [0, warmup_iterations]
    accumulate = max(1, round(float(np.interp(ni, xi, [1, nbs / batch]))))
    for j, g in enumerate(optimizer.param_groups):
        g["lr"] = float(np.interp(ni, xi, [warmup_bias_lr if j == 0 else 0.0, g["initial_lr"] * lr_factor]))
        if "momentum" in g:
            g["momentum"] = float(np.interp(ni, xi, [warmup_momentum, momentum]))
    return accumulate


def optimizer_step(model: nn.Module, optimizer: torch.optim.Optimizer, scaler: torch.amp.GradScaler,
                   ema: ModelEMA) -> None:
    """Unscale the gradients, clip their norm at 10, step, reset the gradients and update the EMA."""
    scaler.unscale_(optimizer)
    torch.nn.utils.clip_grad_norm_(model.parameters(), max_norm=10.0)
    scaler.step(optimizer)
    scaler.update()
    optimizer.zero_grad(set_to_none=True)
    ema.update(model)
