"""Training of the edge refiner on caches from :func:`sunkit.seg.refine.cache.build_cache`."""

from __future__ import annotations

import json
import logging
import math
import os
import time
from collections.abc import Sequence

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from sunkit.errors import ModelError, ValidationError
from sunkit.seg.refine.model import EDGE, EdgeRefiner, save_refiner

__all__ = ["train_refiner"]

logger = logging.getLogger(__name__)


def _iou(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Per-sample IoU of two ``[B, R, R]`` bool masks (1 when both are empty)."""
    inter = (pred & target).flatten(1).sum(1).float()
    union = (pred | target).flatten(1).sum(1).float()
    return torch.where(union > 0, inter / union.clamp(min=1), torch.ones_like(union))


def _augment(x: torch.Tensor, y: torch.Tensor, gen: torch.Generator) -> tuple[torch.Tensor, torch.Tensor]:
    """Random left-right flip, brightness/contrast jitter of the RGB, and a random power on the
    model probabilities (so the refiner does not trust one calibration)."""
    b = x.shape[0]
    flip = torch.rand(b, generator=gen) < 0.5
    x = torch.where(flip[:, None, None, None], x.flip(-1), x)
    y = torch.where(flip[:, None, None, None], y.flip(-1), y)
    gain = 0.8 + 0.4 * torch.rand(b, 1, 1, 1, generator=gen)
    bias = 0.1 * (torch.rand(b, 1, 1, 1, generator=gen) - 0.5)
    rgb = x[:, :3]
    mean = rgb.mean((1, 2, 3), keepdim=True)
    rgb = ((rgb - mean) * gain + mean + bias).clamp(0, 1)
    gamma = torch.exp(0.35 * (2 * torch.rand(b, 1, 1, 1, generator=gen) - 1))
    p = x[:, 3:].clamp(0, 1) ** gamma
    return torch.cat([rgb, p], 1), y


def _loss(logit: torch.Tensor, target: torch.Tensor, *, dice: str = "batch", fp_weight: float = 0.5) -> torch.Tensor:
    """BCE on the coverage plus a soft Tversky term, ``[B, 1, R, R]`` each.

    The Tversky index is ``TP / (TP + a FP + (1 - a) FN)`` with ``a = fp_weight``; 0.5 is the Dice
    overlap. A larger ``fp_weight`` asks for precision over recall: the band measurement tolerates
    missing band (it skips sectors) but not band painted onto petals or the back of the head.
    ``dice="batch"`` sums the overlap over the whole batch, so that a crop without disc edge (or with a
    sliver of a few pixels) is not rewarded for an empty prediction the way a per-crop term
    (``dice="sample"``) rewards it.
    """
    if not 0.0 < fp_weight < 1.0:
        raise ValidationError(f"fp_weight: expected a value in (0, 1), got {fp_weight!r}")
    bce = F.binary_cross_entropy_with_logits(logit, target)
    p = torch.sigmoid(logit).flatten(1)
    t = target.flatten(1)
    if dice not in ("batch", "sample"):
        raise ValidationError(f"dice: expected 'batch' or 'sample', got {dice!r}")
    dims = (1,) if dice == "sample" else (0, 1)  # per crop, or over the whole batch
    tp, fp, fn = (p * t).sum(dims), (p * (1 - t)).sum(dims), ((1 - p) * t).sum(dims)
    d = 1 - (tp + 0.5) / (tp + fp_weight * fp + (1.0 - fp_weight) * fn + 0.5)
    return bce + 0.5 * d.mean()


def train_refiner(
    cache: str | os.PathLike[str] | Sequence[str | os.PathLike[str]],
    out: str | os.PathLike[str],
    *,
    epochs: int = 30,
    batch: int = 16,
    lr: float = 2e-3,
    width: int = 12,
    val_fraction: float = 0.1,
    seed: int = 0,
    threads: int | None = None,
    prior_threshold: float = 0.6,
    dice: str = "batch",
    fp_weight: float = 0.5,
    log: str | os.PathLike[str] | None = None,
) -> dict:
    """Train an :class:`EdgeRefiner` on caches from :func:`build_cache` (AdamW, cosine decay).

    Plants are split into train and validation (``val_fraction``, seeded); each epoch logs the
    validation edge IoU at ``R`` (mean over the crops that show disc edge) of the model's mask (its
    probability above ``prior_threshold``, the deployed edge threshold) and of the refined mask. The last epoch is written to ``out``.

    Returns
    -------
    dict
        The last epoch's log row.
    """
    if threads:
        torch.set_num_threads(int(threads))
    caches = [cache] if isinstance(cache, str | os.PathLike) else list(cache)
    parts = [np.load(c) for c in caches]
    shas = {str(p["weights_sha256"]) if "weights_sha256" in p.files else None for p in parts}
    if len(shas) > 1:
        raise ValidationError(f"caches {', '.join(map(str, caches))}: built with different segmentation weights")
    weights_sha = shas.pop()
    x = np.concatenate([p["x"] for p in parts])
    y = np.concatenate([p["y"] for p in parts])
    pid = np.concatenate([[f"{i}:{v}" for v in p["plant_id"]] for i, p in enumerate(parts)])
    size = x.shape[-1]
    rng = np.random.default_rng(seed)
    plants = np.unique(pid)
    val_plants = set(rng.choice(plants, max(1, int(round(len(plants) * val_fraction))), replace=False))
    is_val = np.array([p in val_plants for p in pid])
    xt, yt = torch.from_numpy(x[~is_val]), torch.from_numpy(y[~is_val])
    xv, yv = torch.from_numpy(x[is_val]).float() / 255, torch.from_numpy(y[is_val, EDGE:EDGE + 1]).float() / 255
    torch.manual_seed(seed)
    gen = torch.Generator().manual_seed(seed)
    model = EdgeRefiner(width=width, size=size)
    opt = torch.optim.AdamW(model.parameters(), lr=lr, weight_decay=1e-4)
    n = len(xt)
    steps = epochs * math.ceil(n / batch)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=lr, total_steps=steps, pct_start=0.1)
    rows = []
    log_f = open(log, "a") if log else None
    try:
        for ep in range(epochs):
            model.train()
            t0 = time.perf_counter()
            order = torch.randperm(n, generator=gen)
            tot = 0.0
            for i in range(0, n, batch):
                idx = order[i:i + batch]
                xb, yb = _augment(xt[idx].float() / 255, yt[idx, EDGE:EDGE + 1].float() / 255, gen)
                loss = _loss(model(xb), yb, dice=dice, fp_weight=fp_weight)
                if not torch.isfinite(loss):
                    raise ModelError(f"refiner: non-finite loss at epoch {ep + 1}")
                opt.zero_grad(set_to_none=True)
                loss.backward()
                nn.utils.clip_grad_norm_(model.parameters(), 10.0)
                opt.step()
                sched.step()
                tot += float(loss.detach()) * len(idx)
            model.eval()
            with torch.inference_mode():
                lv = torch.cat([model(xv[i:i + 32]) for i in range(0, len(xv), 32)]) if len(xv) else torch.zeros(0, 1, size, size)
            tgt = yv[:, 0] > 0.5
            has = tgt.flatten(1).any(1)  # IoU over the crops that show some disc edge
            row = {
                "epoch": ep + 1,
                "train_loss": tot / n,
                "val_loss": float(_loss(lv, yv, dice=dice, fp_weight=fp_weight)) if len(xv) else float("nan"),
                "val_iou_model": float(_iou(xv[:, 4] > prior_threshold, tgt)[has].mean()) if has.any() else float("nan"),
                "val_iou_refined": float(_iou(lv[:, 0] > 0, tgt)[has].mean()) if has.any() else float("nan"),
                "epoch_s": time.perf_counter() - t0,
            }
            rows.append(row)
            msg = json.dumps({k: round(v, 4) if isinstance(v, float) else v for k, v in row.items()})
            logger.info(msg)
            if log_f:
                log_f.write(msg + "\n")
                log_f.flush()
    finally:
        if log_f:
            log_f.close()
    save_refiner(model, out, meta={"caches": [str(c) for c in caches], "weights_sha256": weights_sha,
                                   "epochs": epochs, "batch": batch, "lr": lr, "width": width, "dice": dice,
                                   "fp_weight": fp_weight,
                                   "seed": seed, "train_examples": int(n), "val_examples": int(len(xv)),
                                   "last": rows[-1]})
    return rows[-1]
