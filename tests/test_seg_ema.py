"""ModelEMA: the decay ramp, float entries only, the source model untouched."""

import math

import torch
from torch import nn

from sunkit.seg.ema import ModelEMA


def test_ema_update_follows_the_decay_ramp():
    torch.manual_seed(0)
    model = nn.Sequential(nn.Linear(3, 2), nn.BatchNorm1d(2))
    ema = ModelEMA(model, decay=0.9, tau=2.0)
    assert not ema.ema.training and not any(p.requires_grad for p in ema.ema.parameters())
    start = {k: v.clone() for k, v in ema.ema.state_dict().items()}
    with torch.no_grad():
        for p in model.parameters():
            p.add_(1.0)
    ema.update(model)
    d = 0.9 * (1 - math.exp(-1 / 2.0))
    for k, v in ema.ema.state_dict().items():
        if v.dtype.is_floating_point:
            assert torch.allclose(v, d * start[k] + (1 - d) * model.state_dict()[k]), k
        else:  # integer entries (BN's num_batches_tracked) are not averaged
            assert torch.equal(v, start[k]), k
    assert ema.updates == 1
