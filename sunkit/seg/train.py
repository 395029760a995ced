"""Train a segmentation model: the reference recipe in a loop that reads top to bottom.

:func:`train` sets the run up (config, seeds, data, model, resolved values, optimizer, EMA; or the
state of ``last.pt`` when resuming), then per epoch calls :func:`train_one_epoch` (the epoch's
learning rate, its seeded shuffle and augmentation, forward / loss / backward with warm-up and
gradient accumulation, optimizer steps with gradient clipping and EMA), :func:`evaluate` (the EMA
model on the ``val`` split) and :func:`checkpoint` (a row of ``results.csv``, ``last.pt`` and
``best.pt``, written atomically).  Every epoch is self-contained (a pending accumulation is flushed
at its end), so ``resume=True`` continues a killed run from its last checkpoint to the same final
state as an uninterrupted run.

The run folder's files and the checkpoint layout are described in :mod:`sunkit.seg.checkpoint`;
the command line is ``sunkit train`` (:mod:`sunkit.cli.train`).
"""

from __future__ import annotations

import logging
import random
import sys
import time
from pathlib import Path

import numpy as np
import torch
from torch import nn
from tqdm.auto import tqdm

from sunkit.errors import ModelError
from sunkit.io import CLASS_NAMES, read_samples
from sunkit.provenance import hash_file
from sunkit.seg.checkpoint import (
    RunFiles,
    load_checkpoint,
    read_results,
    run_metadata,
    save_checkpoint,
    write_results,
)
from sunkit.seg.data import SegDataset, build_dataloader
from sunkit.seg.ema import ModelEMA
from sunkit.seg.loss import LOSS_NAMES, SegmentationLoss
from sunkit.seg.model import build_model
from sunkit.seg.optim import build_optimizer, lr_schedule, optimizer_step, warm_up
from sunkit.seg.resolved import ResolvedTraining, fit_epochs_to_budget, resolve_training
from sunkit.seg.train_config import TrainConfig
from sunkit.seg.val import validate
from sunkit.seg.weights import checkpoint_to_weights, load_weights, resolve_weights, save_weights

__all__ = ["train", "train_one_epoch", "evaluate", "checkpoint"]

log = logging.getLogger(__name__)

#: Settings a resumed run takes from the call, not from the checkpoint's config.
RESUME_OVERRIDES = ("device", "workers", "threads", "progress")


def train(config: TrainConfig | dict | str | Path, *, stop_after_epochs: int | None = None) -> Path:
    """Train a segmentation model and write its checkpoints.

    Parameters
    ----------
    config : TrainConfig, dict or path to a YAML file
        The run's settings (a dict or file in the nested or the flat form, see
        :meth:`TrainConfig.from_dict`).
    stop_after_epochs : int, optional
        Stop cleanly after this many epochs of this call, leaving a resumable run (the schedule
        length stays the resolved epoch count).

    Returns
    -------
    Path
        ``best.pt`` in the run folder (``last.pt`` when no validation metrics were computed).

    Raises
    ------
    ModelError
        A non-finite loss, a missing checkpoint on resume, unusable initial weights or device.
    ValidationError
        A bad config field or an unusable dataset.
    """
    cfg = _as_config(config)
    files = RunFiles(cfg.out)
    ckpt, previous = None, None
    if cfg.resume:
        ckpt = load_checkpoint(files.last)
        previous = ResolvedTraining.from_checkpoint(ckpt, where=str(files.last))
        saved = TrainConfig.from_dict(ckpt["config"], where=str(files.last))
        cfg = saved.replace(**{k: getattr(cfg, k) for k in RESUME_OVERRIDES}, resume=True, out=str(files.root))

    device = torch.device(cfg.device)
    if device.type == "cuda" and not torch.cuda.is_available():
        raise ModelError(f"device {cfg.device!r} requested but CUDA is not available")
    torch.set_num_threads(max(int(cfg.threads), 1))
    use_amp = bool(cfg.amp) and device.type == "cuda"

    random.seed(cfg.seed)
    np.random.seed(cfg.seed)
    torch.manual_seed(cfg.seed)

    # data, model and loss (this order: the model's initialisation draws from the seeded generator)
    classes = list(cfg.classes) if cfg.classes is not None else list(range(len(CLASS_NAMES)))
    nc = len(classes)
    dataset = SegDataset(cfg.data, split="train", imgsz=cfg.imgsz, augment=True, hyp=cfg.augment, classes=classes,
                         seed=cfg.seed, cache=cfg.cache, progress=cfg.progress, depth_channel=cfg.depth_channel)
    val = cfg.val and _has_val_rows(cfg.data)
    if cfg.val and not val:
        log.warning("%s: no labelled rows with split 'val'; training without validation", cfg.data)
    model = build_model(cfg.variant, num_classes=nc, scale=cfg.model_scale,
                        in_channels=4 if cfg.depth_channel else 3, proto_skip=cfg.proto_skip).to(device)
    init_sha = _load_init_weights(model, cfg, nc) if cfg.init_weights and not cfg.resume else None
    for name, p in model.named_parameters():
        if ".dfl" in name or name.startswith("dfl"):
            p.requires_grad_(False)
    criterion = SegmentationLoss.from_model(model, box_gain=cfg.box, cls_gain=cfg.cls, dfl_gain=cfg.dfl,
                                            skip_empty_masks=cfg.skip_empty_masks,
                                            mask_boundary_weight=cfg.mask_boundary_weight,
                                            mask_profile_weight=cfg.mask_profile_weight)

    # what the run resolves, then the optimizer, EMA and loss scaler it uses
    res = resolve_training(cfg, n_train=len(dataset), val=val, init_weights_sha256=init_sha, previous=previous)
    optimizer = build_optimizer(model, name=res.optimizer, lr0=res.lr0, momentum=res.momentum,
                                weight_decay=res.weight_decay_scaled)
    ema = ModelEMA(model)
    scaler = torch.amp.GradScaler("cuda", enabled=use_amp)

    start_epoch, best_fitness, wall_s, rows = 0, None, 0.0, []
    if ckpt is not None:
        model.load_state_dict(ckpt["model"])
        ema.ema.load_state_dict(ckpt["ema"])
        ema.updates = int(ckpt["ema_updates"])
        optimizer.load_state_dict(ckpt["optimizer"])
        scaler.load_state_dict(ckpt["scaler"])
        torch.set_rng_state(ckpt["torch_rng"])
        start_epoch, best_fitness, wall_s = int(ckpt["epoch"]), ckpt["best_fitness"], float(ckpt["wall_time_s"])
        rows = read_results(files.results, up_to_epoch=start_epoch)
        log.info("resuming %s from epoch %d of %d", files.root, start_epoch, res.epochs)
    cfg.to_yaml(files.config)
    res.to_yaml(files.resolved)
    meta = run_metadata(device, cfg.threads)
    log.info("training %s (%d classes) on %d images, %d batches/epoch, %s lr0=%g, device %s", cfg.variant, nc,
             res.n_train, res.batches_per_epoch, res.optimizer, res.lr0, meta["device"])

    epochs_this_call = 0
    epoch = start_epoch
    while epoch < res.epochs:
        t_epoch = time.perf_counter()
        losses, n_seen = train_one_epoch(model, criterion, dataset, optimizer, scaler, ema, cfg=cfg, res=res,
                                         epoch=epoch, device=device, use_amp=use_amp)
        train_s = time.perf_counter() - t_epoch
        metrics = evaluate(ema.ema, cfg, res, epoch=epoch, device=device)
        fitness = _fitness(metrics)
        is_best = fitness is not None and (best_fitness is None or fitness > best_fitness)
        if is_best:
            best_fitness = fitness
        epoch_s = time.perf_counter() - t_epoch
        wall_s += epoch_s
        epoch += 1
        epochs_this_call += 1

        if epoch == 1 and cfg.time_budget_min is not None and res.first_epoch_s is None:
            res = fit_epochs_to_budget(res, cfg.time_budget_min, epoch_s)
            log.info("time budget %.1f min, first epoch %.1f s: schedule fixed at %d epochs",
                     cfg.time_budget_min, epoch_s, res.epochs)
            res.to_yaml(files.resolved)

        row = {
            "epoch": epoch,
            "time_s": round(epoch_s, 2),
            "train_s": round(train_s, 2),
            "imgs_per_s": round(n_seen / max(train_s, 1e-9), 3),
            "lr": optimizer.param_groups[1]["lr"],
            **{f"train/{n}": v for n, v in losses.items()},
            **{f"val/{k}": v for k, v in metrics.items()},
        }
        rows.append(row)
        state = {
            "epoch": epoch,
            "model": model.state_dict(),
            "ema": ema.ema.state_dict(),
            "ema_updates": ema.updates,
            "optimizer": optimizer.state_dict(),
            "scaler": scaler.state_dict(),
            "torch_rng": torch.get_rng_state(),
            "best_fitness": best_fitness,
            "metrics": metrics,
            "config": cfg.to_dict(),
            "resolved": res.to_dict(),
            "wall_time_s": wall_s,
            **meta,
        }
        checkpoint(files, state, rows, is_best=is_best)
        if cfg.save_period and epoch % cfg.save_period == 0:
            snapshot = checkpoint_to_weights(state)
            save_weights(snapshot.pop("model_state"), files.root / f"epoch{epoch:03d}.pt", meta=snapshot)
        log.info("epoch %d/%d %.0f s (%.2f img/s) %s%s", epoch, res.epochs, epoch_s, row["imgs_per_s"],
                 " ".join(f"{n}={row[f'train/{n}']:.3f}" for n in LOSS_NAMES),
                 "".join(f" {k}={metrics[k]:.3f}" for k in ("box_map50", "mask_map50", "mask_map") if k in metrics))
        if stop_after_epochs is not None and epochs_this_call >= stop_after_epochs:
            break
    return files.best if files.best.is_file() else files.last


def train_one_epoch(
    model: nn.Module,
    criterion: SegmentationLoss,
    dataset: SegDataset,
    optimizer: torch.optim.Optimizer,
    scaler: torch.amp.GradScaler,
    ema: ModelEMA,
    *,
    cfg: TrainConfig,
    res: ResolvedTraining,
    epoch: int,
    device: torch.device,
    use_amp: bool,
) -> tuple[dict[str, float], int]:
    """Train one epoch (0-based ``epoch``) and end it with an optimizer step.

    Sets the epoch's learning rate (``res.epochs`` long schedule), closes the mosaic for the last
    ``cfg.close_mosaic`` epochs, draws the epoch's loader (seeded by ``cfg.seed`` and ``epoch``,
    ``res.batches_per_epoch`` batches), and per batch: warm-up of learning rates, momentum and
    accumulation during the first ``res.warmup_iterations`` iterations, forward and loss
    (autocast when ``use_amp``), backward, and an optimizer step (with EMA update) every
    ``accumulate`` batches.

    Returns
    -------
    losses : dict of str to float
        The epoch's mean of each loss component (:data:`sunkit.seg.loss.LOSS_NAMES`) per image.
    n_images : int
        Images trained on.

    Raises
    ------
    ModelError
        A non-finite loss.
    """
    nb, nw = res.batches_per_epoch, res.warmup_iterations
    lf = lr_schedule(epochs=res.epochs, lrf=cfg.lrf, cos_lr=cfg.cos_lr)
    for g in optimizer.param_groups:
        g["lr"] = g["initial_lr"] * lf(epoch)
    close_start = max(res.epochs - cfg.close_mosaic, 1)  # the first epoch always uses mosaic
    if cfg.close_mosaic and epoch >= close_start:
        dataset.close_mosaic()
        if epoch == close_start:
            log.info("epoch %d: closing mosaic for the last %d epochs", epoch + 1, res.epochs - close_start)
    loader = build_dataloader(dataset, batch=cfg.batch, workers=cfg.workers, shuffle=True, seed=cfg.seed,
                              epoch=epoch, max_batches=nb)
    model.train()
    optimizer.zero_grad(set_to_none=True)
    last_opt_step = nb * epoch - 1
    accumulate = res.accumulate
    sums = torch.zeros(4)
    n_seen, last_ni = 0, None
    pbar = tqdm(loader, total=nb, desc=f"epoch {epoch + 1}/{res.epochs}", disable=not cfg.progress,
                mininterval=1.0 if sys.stderr.isatty() else 30.0, leave=False)
    for i, batch in enumerate(pbar):
        if i >= nb:
            break
        ni = i + nb * epoch
        last_ni = ni
        if ni <= nw:
            accumulate = warm_up(optimizer, ni, warmup_iterations=nw, lr_factor=lf(epoch),
                                 warmup_bias_lr=res.warmup_bias_lr, warmup_momentum=cfg.warmup_momentum,
                                 momentum=res.momentum, nbs=cfg.nbs, batch=cfg.batch)
        imgs = batch["img"].to(device, non_blocking=True).float() / 255.0  # [B, 3, imgsz, imgsz]
        with torch.autocast(device_type=device.type, enabled=use_amp):
            preds = model(imgs)
            loss, items = criterion(preds, batch)
        if not torch.isfinite(loss):
            raise ModelError(
                f"non-finite training loss at epoch {epoch + 1}, batch {i + 1}: "
                + ", ".join(f"{n}={v:.4g}" for n, v in zip(LOSS_NAMES, items.tolist(), strict=True))
                + f"; lr={optimizer.param_groups[1]['lr']:.3g}. Lower lr0 or check the labels."
            )
        scaler.scale(loss).backward()
        if ni - last_opt_step >= accumulate:
            optimizer_step(model, optimizer, scaler, ema)
            last_opt_step = ni
        sums += items.cpu() * imgs.shape[0]
        n_seen += imgs.shape[0]
        if cfg.progress:
            pbar.set_postfix({n.split("_")[0]: f"{v:.3f}" for n, v in zip(LOSS_NAMES, (sums / n_seen).tolist(),
                                                                           strict=True)})
    pbar.close()
    if last_ni is not None and last_opt_step < last_ni:
        optimizer_step(model, optimizer, scaler, ema)  # flush: every epoch ends with an update
    means = (sums / max(n_seen, 1)).tolist()
    return {n: float(v) for n, v in zip(LOSS_NAMES, means, strict=True)}, n_seen


def evaluate(model: nn.Module, cfg: TrainConfig, res: ResolvedTraining, *, epoch: int,
             device: torch.device) -> dict[str, float]:
    """Validation metrics of ``model`` after epoch ``epoch`` (0-based), or ``{}`` when not due.

    Validates (:func:`sunkit.seg.val.validate` on the ``val`` split, at most ``cfg.val_max_images``
    images, the run's classes) when ``res.val`` and the epoch is a multiple of ``cfg.val_interval``
    or the last one of the schedule.

    Returns
    -------
    dict of str to float
        The numeric metrics (``box_map``, ``mask_map50``, per-class ``mask_P_<name>``, ...).
    """
    due = (epoch + 1) % max(cfg.val_interval, 1) == 0 or epoch + 1 >= res.epochs
    if not (res.val and due):
        return {}
    kwargs = dict(split="val", imgsz=cfg.imgsz, batch=2 * cfg.batch, device=str(device),
                  max_images=cfg.val_max_images)
    if cfg.classes is not None:
        kwargs["classes"] = list(cfg.classes)
    metrics = validate(model, cfg.data, **kwargs)
    return {k: float(v) for k, v in metrics.items() if isinstance(v, int | float | np.floating | np.integer)}


def checkpoint(files: RunFiles, state: dict, rows: list[dict], *, is_best: bool) -> None:
    """Write the epoch's results: ``results.csv`` (all ``rows``), ``last.pt`` and, when ``is_best``,
    ``best.pt`` (the checkpoint dict ``state``, layout in :mod:`sunkit.seg.checkpoint`)."""
    write_results(rows, files.results)
    save_checkpoint(state, files.last)
    if is_best:
        save_checkpoint(state, files.best)


def _as_config(config: TrainConfig | dict | str | Path) -> TrainConfig:
    if isinstance(config, str | Path):
        return TrainConfig.from_yaml(config)
    if isinstance(config, dict):
        return TrainConfig.from_dict(config)
    config.validate()
    return config


def _has_val_rows(samples_csv: str) -> bool:
    df = read_samples(samples_csv)
    return bool(((df["split"] == "val") & (df["labels"].astype(str) != "")).any())


def _fitness(metrics: dict) -> float | None:
    """Checkpoint selection: box mAP50-95 + mask mAP50-95."""
    if "box_map" in metrics and "mask_map" in metrics:
        return metrics["box_map"] + metrics["mask_map"]
    return None


def _load_init_weights(model: nn.Module, cfg: TrainConfig, nc: int) -> str:
    """Load ``cfg.init_weights`` into ``model`` (cut to ``cfg.init_classes``); returns the file's sha256.
    ``"shipped"`` and ``"shipped-edge"`` name the shipped weights (:func:`sunkit.seg.weights.resolve_weights`)."""
    path = resolve_weights(cfg.init_weights)
    init_model, init_meta = load_weights(path, device="cpu")
    if init_meta.get("ensemble_members"):
        raise ModelError(f"{cfg.init_weights}: an ensemble cannot initialise a training run; pass one of its "
                         f"members ({', '.join(m['source'] for m in init_meta['ensemble_members'])})")
    init_nc = len(cfg.init_classes) if cfg.init_classes is not None else int(init_meta.get("num_classes", -1))
    if init_meta.get("variant") != cfg.variant or init_nc != nc:
        raise ModelError(
            f"{cfg.init_weights}: init weights are {init_meta.get('variant')} with "
            f"{init_meta.get('num_classes')} classes (init_classes {_as_list(cfg.init_classes)}); "
            f"this run is {cfg.variant} with {nc}"
        )
    state = _with_new_skip(init_model.float().state_dict(), model.state_dict())
    if cfg.init_classes is not None:
        state = _select_classes(state, model.state_dict(), list(cfg.init_classes), where=cfg.init_weights)
    state = _widen_input(state, model.state_dict(), where=cfg.init_weights)
    model.load_state_dict(state)
    return hash_file(path)


def _with_new_skip(state: dict, target: dict) -> dict:
    """``state`` with the prototype skip's tensors (``head.proto.fine*``) of ``target`` added where
    the init model has none: the skip starts as built, its last convolution at zero."""
    new = {k: v for k, v in target.items() if k.startswith("head.proto.fine") and k not in state}
    return {**state, **new} if new else state


def _widen_input(state: dict, target: dict, *, where: str) -> dict:
    """``state`` of a 3-channel model fitted to a 4-channel ``target``: the first convolution's weight
    ``[c, 3, k, k]`` gains a zero depth slice ``[c, 1, k, k]``, so the outputs are the init model's
    until training moves it. Any other mismatch is left for ``load_state_dict`` to report."""
    key = "layers.0.conv.weight"
    src, dst = state.get(key), target.get(key)
    if src is None or dst is None or src.shape == dst.shape:
        return state
    if src.shape[1] == 3 and dst.shape[1] == 4 and src.shape[0] == dst.shape[0] and src.shape[2:] == dst.shape[2:]:
        zeros = torch.zeros((src.shape[0], 1, *src.shape[2:]), dtype=src.dtype)
        return {**state, key: torch.cat([src, zeros], dim=1)}
    raise ModelError(f"{where}: the init model's input convolution is {tuple(src.shape)}, this model needs "
                     f"{tuple(dst.shape)} (a 4-channel init for a 3-channel run cannot drop its depth weights)")


def _as_list(values):
    return None if values is None else list(values)


def _select_classes(state: dict, target: dict, rows: list[int], *, where: str) -> dict:
    """``state`` with the class-prediction tensors cut to output classes ``rows`` so it fits ``target``
    (the tensors whose first dimension is the class count; all others must match as they are)."""
    out = {}
    for k, v in target.items():
        if k not in state:
            raise ModelError(f"{where}: init weights lack tensor {k}")
        src = state[k]
        if src.shape != v.shape:
            if (src.ndim == v.ndim and src.shape[1:] == v.shape[1:] and v.shape[0] == len(rows)
                    and max(rows) < src.shape[0]):
                src = src[list(rows)].clone()
            else:
                raise ModelError(f"{where}: tensor {k} is {tuple(src.shape)}, this model needs {tuple(v.shape)}")
        out[k] = src
    return out
