"""Exponential moving average of a model's weights, the model that is validated and exported."""

from __future__ import annotations

import math
from copy import deepcopy

import torch
from torch import nn

__all__ = ["ModelEMA"]


class ModelEMA:
    """Exponential moving average of a model's floating-point state (parameters and BN statistics).

    ``d = decay * (1 - exp(-updates / tau))``; every float entry becomes ``d * ema + (1 - d) * model``,
    so the average follows the model closely early on and ever more slowly later.

    Parameters
    ----------
    model : torch.nn.Module
        The model being trained; a frozen copy of it (eval mode) starts the average.
    decay : float
        Asymptotic decay.
    tau : float
        Number of updates over which the decay ramps up.
    updates : int
        Updates already made (a resumed run).

    Attributes
    ----------
    ema : torch.nn.Module
        The averaged model.
    updates : int
        Updates made so far.
    """

    def __init__(self, model: nn.Module, *, decay: float = 0.9999, tau: float = 2000.0, updates: int = 0):
        self.ema = deepcopy(model).eval()
        for p in self.ema.parameters():
            p.requires_grad_(False)
        self.decay, self.tau, self.updates = float(decay), float(tau), int(updates)

    @torch.no_grad()
    def update(self, model: nn.Module) -> None:
        """One EMA step after an optimizer step."""
        self.updates += 1
        d = self.decay * (1 - math.exp(-self.updates / self.tau))
        msd = model.state_dict()
        for k, v in self.ema.state_dict().items():
            if v.dtype.is_floating_point:
                v.mul_(d).add_(msd[k].detach(), alpha=1 - d)
