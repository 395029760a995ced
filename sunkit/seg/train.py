"""Train a segmentation model (MODEL_SPEC §5): the reference recipe in a loop that reads top to bottom.

Per epoch: set the learning rate of the schedule, build that epoch's loader (seeded shuffle and
augmentation), forward / loss / backward with warm-up and gradient accumulation, optimizer steps
with gradient clipping and EMA, then validate the EMA model, append a row to ``results.csv`` and
write ``last.pt`` (and ``best.pt``) atomically.  Every epoch is self-contained (a pending
accumulation is flushed at its end), so ``resume=True`` continues a killed run from its last
checkpoint to the same final state as an uninterrupted run.

Command line (also ``sunkit train``)::

    python -m sunkit.seg.train --config run.yaml
    python -m sunkit.seg.train --data data/train/samples.csv --epochs 30 --imgsz 320 --out runs/x
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import math
import os
import platform
import random
import sys
import time
from collections.abc import Sequence
from copy import deepcopy
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
import torch
import yaml
from torch import nn
from tqdm.auto import tqdm

import sunkit
from sunkit.errors import DataFileError, ModelError, ValidationError
from sunkit.io import CLASS_NAMES
from sunkit.seg.augment import AugmentConfig
from sunkit.seg.data import SegDataset, build_dataloader
from sunkit.seg.loss import LOSS_NAMES, SegmentationLoss
from sunkit.seg.weights import save_weights

__all__ = ["TrainConfig", "ModelEMA", "train", "export_weights", "checkpoint_to_weights", "main"]

log = logging.getLogger(__name__)


# ---------------------------------------------------------------------------------------------- config
@dataclass
class TrainConfig:
    """Everything a training run depends on; saved, resolved, inside every checkpoint.

    Parameters
    ----------
    data : str
        ``samples.csv`` with ``split`` ``train`` (training) and ``val`` (validation) rows.
    variant : str
        Registered model variant (``mbla-yolo``, ``yolo11n-seg``, ``yolo11n-seg-ckmb``, ``yolo11n-seg-ladh``).
    model_scale : str
        Model size key (``n``).
    epochs : int
        Length of the schedule (the maximum when ``time_budget_min`` is set).
    imgsz : int
        Training image side in pixels (multiple of 32).
    batch : int
        Images per forward pass.
    out : str
        Run folder: ``last.pt``, ``best.pt``, ``results.csv``, ``config.yaml``.
    workers : int
        Data-loading processes (0 loads in the main process).
    seed : int
        Seed of the initial weights, the shuffle and the augmentation.
    device : str
        ``cpu``, ``cuda`` or ``cuda:N``.
    resume : bool
        Continue the run in ``out`` from ``last.pt`` (its saved config wins, except ``device``,
        ``workers``, ``threads``, ``progress``).
    classes : list of int or None
        Dataset classes to train (``[0]`` disc surface only, ``[1]`` disc edge only); None: both.
    close_mosaic : int
        Train the last this many epochs without mosaic.
    cos_lr : bool
        Cosine instead of linear learning-rate decay.
    optimizer : str
        ``auto`` (the reference rule: AdamW for small sets, SGD beyond 10k iterations), ``AdamW`` or ``SGD``.
    lr0, lrf : float
        Initial learning rate (ignored under ``auto``) and final fraction of it.
    momentum, weight_decay : float
        SGD momentum / Adam beta1 and the weight decay (scaled by ``batch * accumulate / nbs``).
    warmup_epochs, warmup_momentum, warmup_bias_lr : float
        Warm-up length in epochs, starting momentum and bias learning rate.
    warmup_min_iters : int
        The warm-up lasts at least this many iterations (the reference uses 100).
    nbs : int
        Nominal batch size: gradients are accumulated over ``round(nbs / batch)`` batches.
    box, cls, dfl : float
        Loss gains (the mask loss uses ``box``).
    mosaic, scale, translate, hsv_h, hsv_s, hsv_v, fliplr : float
        Augmentation strengths (see :class:`sunkit.seg.augment.AugmentConfig`).
    zoom, zoom_min, zoom_max, zoom_jitter : float
        Head-centred zoom crops for a two-pass predictor (:class:`sunkit.seg.augment.AugmentConfig`);
        weights trained with ``zoom > 0`` make :func:`sunkit.seg.predict.load_predictor` default to
        the two-pass (zoom) prediction.
    white_balance, blur, noise : float
        Photometric shifts (:func:`sunkit.seg.augment.augment_photometric`); 0 is the reference.
    amp : bool
        Mixed precision; only ever used on CUDA.
    threads : int
        torch threads of the main process.
    cache : bool
        Keep decoded, resized training images in memory.
    val : bool
        Validate the EMA model after every epoch (``sunkit.seg.val.validate``).
    val_max_images : int or None
        Validate on at most this many images of the ``val`` split.
    val_interval : int
        Validate every this many epochs (and always after the last one).
    time_budget_min : float or None
        Fix ``epochs`` after the first epoch so the run fits this many minutes (capped by ``epochs``);
        the resolved epoch count is saved in the config, so the run is reproducible without it.
    max_batches : int or None
        Cap the batches of an epoch.  Every epoch draws its own shuffle, so a capped epoch is a fresh
        random subset of the training set: short epochs (frequent checkpoints and validation) on
        a slow machine.
    progress : bool
        Show a progress bar with the losses.
    init_weights : str or None
        Start from these weights (a ``sunkit/weights`` file or a checkpoint; same variant and class
        count) instead of a random initialisation: a fine-tuning run. The file's sha256 is recorded.
    init_classes : list of int or None
        With ``init_weights`` of more output classes than this run trains: the init model's output
        classes whose class-prediction rows start this run's classes (``[1]`` starts a disc-edge-only
        model from a two-class model's edge class); every other tensor is copied whole.
    skip_empty_masks : bool
        Leave positives whose mask vanishes at prototype resolution out of the mask loss
        (see :class:`sunkit.seg.loss.SegmentationLoss`).
    """

    data: str = ""
    variant: str = "mbla-yolo"
    model_scale: str = "n"
    epochs: int = 100
    imgsz: int = 320
    batch: int = 16
    out: str = "runs/train"
    workers: int = 2
    seed: int = 0
    device: str = "cpu"
    resume: bool = False
    classes: list[int] | None = None
    close_mosaic: int = 10
    cos_lr: bool = False
    optimizer: str = "auto"
    lr0: float = 0.01
    lrf: float = 0.01
    momentum: float = 0.937
    weight_decay: float = 5e-4
    warmup_epochs: float = 3.0
    warmup_momentum: float = 0.8
    warmup_bias_lr: float = 0.1
    warmup_min_iters: int = 100
    nbs: int = 64
    box: float = 7.5
    cls: float = 0.5
    dfl: float = 1.5
    mosaic: float = 1.0
    scale: float = 0.5
    translate: float = 0.1
    hsv_h: float = 0.015
    hsv_s: float = 0.7
    hsv_v: float = 0.4
    fliplr: float = 0.5
    zoom: float = 0.0
    zoom_min: float = 1.05
    zoom_max: float = 1.9
    zoom_jitter: float = 0.1
    white_balance: float = 0.0
    blur: float = 0.0
    noise: float = 0.0
    amp: bool = True
    threads: int = 2
    cache: bool = True
    val: bool = True
    val_max_images: int | None = None
    val_interval: int = 1
    time_budget_min: float | None = None
    max_batches: int | None = None
    progress: bool = True
    init_weights: str | None = None
    init_classes: list[int] | None = None
    skip_empty_masks: bool = False
    _resolved: dict = field(default_factory=dict, repr=False)

    def to_dict(self) -> dict:
        """Plain dict of the fields (``_resolved`` included: what ``auto`` choices resolved to)."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, values: dict, *, where: str = "config") -> TrainConfig:
        """Build a config from a mapping; unknown keys raise :class:`ValidationError`."""
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(values) - names)
        if unknown:
            raise ValidationError(
                f"{where}: unknown field(s) {', '.join(unknown)}; expected some of {sorted(names)}"
            )
        cfg = cls(**values)
        cfg.validate(where=where)
        return cfg

    def replace(self, **changes) -> TrainConfig:
        """A copy with some fields changed (validated; unknown names raise :class:`ValidationError`)."""
        values = self.to_dict()
        values.update(changes)
        return TrainConfig.from_dict(values, where="TrainConfig.replace")

    @classmethod
    def from_yaml(cls, path: str | Path) -> TrainConfig:
        """Read a YAML file of fields."""
        path = Path(path)
        if not path.is_file():
            raise DataFileError(f"{path}: training config not found")
        values = yaml.safe_load(path.read_text()) or {}
        if not isinstance(values, dict):
            raise ValidationError(
                f"{path}: expected a mapping of TrainConfig fields, got {type(values).__name__}"
            )
        return cls.from_dict(values, where=str(path))

    def to_yaml(self, path: str | Path) -> Path:
        """Write the fields as YAML (atomically)."""
        path = Path(path)
        tmp = path.with_name(path.name + ".tmp")
        tmp.write_text(yaml.safe_dump(self.to_dict(), sort_keys=False))
        os.replace(tmp, path)
        return path

    def validate(self, *, where: str = "config") -> None:
        """Check ranges; raises :class:`ValidationError` naming the field."""

        def bad(name: str, expected: str) -> ValidationError:
            return ValidationError(f"{where}: field {name} expected {expected}, got {getattr(self, name)!r}")

        if self.epochs < 1:
            raise bad("epochs", "an integer >= 1")
        if self.imgsz < 32 or self.imgsz % 32:
            raise bad("imgsz", "a positive multiple of 32")
        if self.batch < 1:
            raise bad("batch", "an integer >= 1")
        if self.workers < 0:
            raise bad("workers", "an integer >= 0")
        if self.optimizer not in ("auto", "AdamW", "SGD"):
            raise bad("optimizer", "one of auto, AdamW, SGD")
        if self.classes is not None:
            if (
                not self.classes
                or len(set(self.classes)) != len(self.classes)
                or not all(c in range(len(CLASS_NAMES)) for c in self.classes)
            ):
                raise bad("classes", f"null or distinct class ids from 0..{len(CLASS_NAMES) - 1}")
        if self.init_classes is not None and (
            not self.init_classes or len(set(self.init_classes)) != len(self.init_classes)
            or min(self.init_classes) < 0 or not self.init_weights
        ):
            raise bad("init_classes", "null, or distinct class ids of the init_weights model (needs init_weights)")
        if self.max_batches is not None and self.max_batches < 1:
            raise bad("max_batches", "an integer >= 1 or null")
        if self.close_mosaic < 0:
            raise bad("close_mosaic", "an integer >= 0")
        if self.time_budget_min is not None and self.time_budget_min <= 0:
            raise bad("time_budget_min", "a positive number of minutes or null")
        if not 0.0 <= self.zoom <= 1.0:
            raise bad("zoom", "a probability in [0, 1]")
        if not 0.0 < self.zoom_min <= self.zoom_max:
            raise bad("zoom_min", "a positive number <= zoom_max")
        if not 0.0 <= self.zoom_jitter < 0.5:
            raise bad("zoom_jitter", "a fraction in [0, 0.5)")
        if not 0.0 <= self.blur <= 1.0:
            raise bad("blur", "a probability in [0, 1]")
        for name in ("white_balance", "noise"):
            if not getattr(self, name) >= 0.0:
                raise bad(name, "a number >= 0")


# ---------------------------------------------------------------------------------------------- pieces
class ModelEMA:
    """Exponential moving average of a model's floating-point state (parameters and BN statistics).

    ``d = decay * (1 - exp(-updates / tau))``; every float entry becomes ``d * ema + (1 - d) * model``.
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


def _lr_lambda(cfg: TrainConfig, epochs: int):
    if cfg.cos_lr:
        return lambda e: ((1 - math.cos(e * math.pi / epochs)) / 2) * (cfg.lrf - 1) + 1
    return lambda e: (1 - e / epochs) * (1.0 - cfg.lrf) + cfg.lrf


def _resolve_optimizer(cfg: TrainConfig, n_train: int, nc: int) -> None:
    """Resolve ``optimizer='auto'`` into a concrete optimizer, lr0 and momentum (recorded in the config)."""
    if cfg.optimizer != "auto":
        return
    iterations = math.ceil(n_train / max(cfg.batch, 64)) * cfg.epochs
    if iterations > 10_000:
        cfg.optimizer, cfg.lr0, cfg.momentum = "SGD", 0.01, 0.9
    else:
        cfg.optimizer, cfg.lr0, cfg.momentum = "AdamW", round(0.002 * 5 / (4 + nc), 6), 0.9
    cfg.warmup_bias_lr = 0.0
    cfg._resolved["optimizer_auto"] = {"iterations": iterations, "chosen": cfg.optimizer}


def _build_optimizer(model: nn.Module, cfg: TrainConfig, weight_decay: float) -> torch.optim.Optimizer:
    """Three groups: 0 biases (no decay), 1 conv / linear weights (decay), 2 norm weights (no decay)."""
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
    if cfg.optimizer == "AdamW":
        opt = torch.optim.AdamW(g_bias, lr=cfg.lr0, betas=(cfg.momentum, 0.999), weight_decay=0.0)
    else:
        opt = torch.optim.SGD(g_bias, lr=cfg.lr0, momentum=cfg.momentum, nesterov=True)
    opt.add_param_group({"params": g_decay, "weight_decay": weight_decay})
    opt.add_param_group({"params": g_norm, "weight_decay": 0.0})
    for g in opt.param_groups:
        g["initial_lr"] = cfg.lr0
    return opt


def _atomic_save(obj: dict, path: Path) -> None:
    tmp = path.with_name(path.name + ".tmp")
    torch.save(obj, tmp)
    os.replace(tmp, path)


def _device_description(device: torch.device, threads: int) -> str:
    if device.type == "cuda":
        return f"{torch.cuda.get_device_name(device)} (torch {torch.__version__})"
    return f"cpu {platform.processor() or platform.machine()} ({threads} torch threads, torch {torch.__version__})"


def _git_revision() -> str:
    from sunkit.provenance import git_revision

    rev = git_revision()
    if rev is None:
        return "unknown"
    return rev["revision"] + ("-dirty" if rev.get("dirty") else "")


def _validate(model: nn.Module, cfg: TrainConfig, device: torch.device) -> dict:
    """Validation metrics of ``model`` on the ``val`` split; ``{}`` (logged) when unavailable."""
    try:
        from sunkit.seg.val import validate
    except ImportError:
        log.warning("validation skipped: sunkit.seg.val.validate is not available")
        return {}
    kwargs = dict(
        split="val", imgsz=cfg.imgsz, batch=2 * cfg.batch, device=str(device), max_images=cfg.val_max_images
    )
    if cfg.classes is not None:
        kwargs["classes"] = list(cfg.classes)
    metrics = validate(model, cfg.data, **kwargs)
    return {k: float(v) for k, v in metrics.items() if isinstance(v, int | float | np.floating | np.integer)}


def _has_val_rows(samples_csv: str) -> bool:
    from sunkit.io import read_samples

    df = read_samples(samples_csv)
    return bool(((df["split"] == "val") & (df["labels"].astype(str) != "")).any())


def _fitness(metrics: dict) -> float | None:
    """Checkpoint selection: box mAP50-95 + mask mAP50-95 (MODEL_SPEC §5)."""
    if "box_map" in metrics and "mask_map" in metrics:
        return metrics["box_map"] + metrics["mask_map"]
    return None


# ---------------------------------------------------------------------------------------------- train
def _select_classes(state: dict, target: dict, rows: list[int], *, where: str) -> dict:
    """``state`` with the class-prediction tensors cut to output classes ``rows`` so it fits ``target``
    (the tensors whose first dimension is the class count; all others must match as they are)."""
    out = {}
    for k, v in target.items():
        if k not in state:
            raise ModelError(f"{where}: init weights lack tensor {k}")
        src = state[k]
        if src.shape != v.shape:
            if src.ndim == v.ndim and src.shape[1:] == v.shape[1:] and v.shape[0] == len(rows) and max(rows) < src.shape[0]:
                src = src[list(rows)].clone()
            else:
                raise ModelError(f"{where}: tensor {k} is {tuple(src.shape)}, this model needs {tuple(v.shape)}")
        out[k] = src
    return out


def train(config: TrainConfig | dict | str | Path, *, stop_after_epochs: int | None = None) -> Path:
    """Train a segmentation model and write its checkpoints.

    Parameters
    ----------
    config : TrainConfig, dict or path to a YAML file
        The run's settings.
    stop_after_epochs : int, optional
        Stop cleanly after this many epochs of this call, leaving a resumable run (the schedule
        length stays ``config.epochs``).

    Returns
    -------
    Path
        ``best.pt`` in the run folder (``last.pt`` when no validation metrics were computed).

    Raises
    ------
    ModelError
        A non-finite loss, a missing checkpoint on resume, or an unusable device.
    ValidationError
        A bad config field or an unusable dataset.
    """
    if isinstance(config, str | Path):
        cfg = TrainConfig.from_yaml(config)
    elif isinstance(config, dict):
        cfg = TrainConfig.from_dict(config)
    else:
        cfg = deepcopy(config)
        cfg.validate()
    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    last_path, best_path, csv_path = out / "last.pt", out / "best.pt", out / "results.csv"

    ckpt = None
    if cfg.resume:
        if not last_path.is_file():
            raise ModelError(f"{last_path}: no checkpoint to resume from; train without resume first")
        ckpt = torch.load(last_path, map_location="cpu", weights_only=True)
        saved = TrainConfig.from_dict(ckpt["config"], where=str(last_path))
        for k in ("device", "workers", "threads", "progress"):
            setattr(saved, k, getattr(cfg, k))
        saved.resume, saved.out = True, str(out)
        cfg = saved

    device = torch.device(cfg.device)
    if device.type == "cuda" and not torch.cuda.is_available():
        raise ModelError(f"device {cfg.device!r} requested but CUDA is not available")
    torch.set_num_threads(max(int(cfg.threads), 1))
    use_amp = bool(cfg.amp) and device.type == "cuda"

    random.seed(cfg.seed)
    np.random.seed(cfg.seed)
    torch.manual_seed(cfg.seed)

    classes = list(cfg.classes) if cfg.classes is not None else list(range(len(CLASS_NAMES)))
    nc = len(classes)
    # TrainConfig is flat (one YAML level); its augmentation fields carry AugmentConfig's names
    hyp = AugmentConfig(**{f.name: getattr(cfg, f.name) for f in dataclasses.fields(AugmentConfig)})
    dataset = SegDataset(
        cfg.data,
        split="train",
        imgsz=cfg.imgsz,
        augment=True,
        hyp=hyp,
        classes=classes,
        seed=cfg.seed,
        cache=cfg.cache,
        progress=cfg.progress,
    )
    n_train = len(dataset)
    if cfg.val and not _has_val_rows(cfg.data):
        log.warning("%s: no labelled rows with split 'val'; training without validation", cfg.data)
        cfg.val = False

    from sunkit.seg.model import build_model

    model = build_model(cfg.variant, num_classes=nc, scale=cfg.model_scale).to(device)
    if cfg.init_weights and not cfg.resume:
        from sunkit.provenance import hash_file
        from sunkit.seg.weights import load_weights

        init_model, init_meta = load_weights(cfg.init_weights, device="cpu")
        if init_meta.get("ensemble_members"):
            raise ModelError(f"{cfg.init_weights}: an ensemble cannot initialise a training run; pass one of its "
                             f"members ({', '.join(m['source'] for m in init_meta['ensemble_members'])})")
        init_nc = len(cfg.init_classes) if cfg.init_classes is not None else int(init_meta.get("num_classes", -1))
        if init_meta.get("variant") != cfg.variant or init_nc != nc:
            raise ModelError(
                f"{cfg.init_weights}: init weights are {init_meta.get('variant')} with "
                f"{init_meta.get('num_classes')} classes (init_classes {cfg.init_classes}); "
                f"this run is {cfg.variant} with {nc}"
            )
        state = init_model.float().state_dict()
        if cfg.init_classes is not None:
            state = _select_classes(state, model.state_dict(), cfg.init_classes, where=cfg.init_weights)
        model.load_state_dict(state)
        cfg._resolved["init_weights_sha256"] = hash_file(cfg.init_weights)
        del init_model
    for name, p in model.named_parameters():
        if ".dfl" in name or name.startswith("dfl"):
            p.requires_grad_(False)
    criterion = SegmentationLoss.from_model(model, box_gain=cfg.box, cls_gain=cfg.cls, dfl_gain=cfg.dfl,
                                            skip_empty_masks=cfg.skip_empty_masks)

    nb = math.ceil(n_train / cfg.batch)
    if cfg.max_batches is not None:
        nb = min(nb, int(cfg.max_batches))
    if not cfg.resume:
        _resolve_optimizer(cfg, n_train, nc)
    accumulate_full = max(round(cfg.nbs / cfg.batch), 1)
    weight_decay = cfg.weight_decay * cfg.batch * accumulate_full / cfg.nbs
    optimizer = _build_optimizer(model, cfg, weight_decay)
    ema = ModelEMA(model)
    scaler = torch.amp.GradScaler("cuda", enabled=use_amp)
    nw = max(round(cfg.warmup_epochs * nb), cfg.warmup_min_iters) if cfg.warmup_epochs > 0 else -1

    start_epoch, best_fitness, wall_s, rows = 0, None, 0.0, []
    if ckpt is not None:
        model.load_state_dict(ckpt["model"])
        ema.ema.load_state_dict(ckpt["ema"])
        ema.updates = int(ckpt["ema_updates"])
        optimizer.load_state_dict(ckpt["optimizer"])
        scaler.load_state_dict(ckpt["scaler"])
        torch.set_rng_state(ckpt["torch_rng"])
        start_epoch, best_fitness, wall_s = (
            int(ckpt["epoch"]),
            ckpt["best_fitness"],
            float(ckpt["wall_time_s"]),
        )
        if csv_path.is_file():
            rows = [r for r in pd.read_csv(csv_path).to_dict("records") if int(r["epoch"]) <= start_epoch]
        log.info("resuming %s from epoch %d of %d", out, start_epoch, cfg.epochs)
    cfg._resolved.update(
        num_classes=nc,
        classes=classes,
        class_names=[CLASS_NAMES[c] for c in classes],
        n_train=n_train,
        batches_per_epoch=nb,
        accumulate=accumulate_full,
        weight_decay_scaled=weight_decay,
        warmup_iterations=nw,
    )
    cfg.to_yaml(out / "config.yaml")
    meta = {
        "sunkit_version": sunkit.__version__,
        "git_revision": _git_revision(),
        "device": _device_description(device, cfg.threads),
        "torch_version": str(torch.__version__),
    }
    log.info(
        "training %s (%d classes) on %d images, %d batches/epoch, %s lr0=%g, device %s",
        cfg.variant,
        nc,
        n_train,
        nb,
        cfg.optimizer,
        cfg.lr0,
        meta["device"],
    )

    epochs_this_call = 0
    epoch = start_epoch
    while epoch < cfg.epochs:
        t_epoch = time.perf_counter()
        lf = _lr_lambda(cfg, cfg.epochs)
        for g in optimizer.param_groups:
            g["lr"] = g["initial_lr"] * lf(epoch)
        close_start = max(cfg.epochs - cfg.close_mosaic, 1)  # the first epoch always uses mosaic
        if cfg.close_mosaic and epoch >= close_start:
            dataset.close_mosaic()
            if epoch == close_start:
                log.info(
                    "epoch %d: closing mosaic for the last %d epochs", epoch + 1, cfg.epochs - close_start
                )
        loader = build_dataloader(
            dataset,
            batch=cfg.batch,
            workers=cfg.workers,
            shuffle=True,
            seed=cfg.seed,
            epoch=epoch,
            max_batches=nb,
        )
        model.train()
        optimizer.zero_grad(set_to_none=True)
        last_opt_step = nb * epoch - 1
        accumulate = accumulate_full
        sums = torch.zeros(4)
        n_seen, last_ni = 0, None
        pbar = tqdm(
            loader,
            total=nb,
            desc=f"epoch {epoch + 1}/{cfg.epochs}",
            disable=not cfg.progress,
            mininterval=1.0 if sys.stderr.isatty() else 30.0,
            leave=False,
        )
        for i, batch in enumerate(pbar):
            if i >= nb:
                break
            ni = i + nb * epoch
            last_ni = ni
            if ni <= nw:
                xi = [0, nw]
                accumulate = max(1, round(float(np.interp(ni, xi, [1, cfg.nbs / cfg.batch]))))
                for j, g in enumerate(optimizer.param_groups):
                    g["lr"] = float(
                        np.interp(
                            ni, xi, [cfg.warmup_bias_lr if j == 0 else 0.0, g["initial_lr"] * lf(epoch)]
                        )
                    )
                    if "momentum" in g:
                        g["momentum"] = float(np.interp(ni, xi, [cfg.warmup_momentum, cfg.momentum]))
            imgs = batch["img"].to(device, non_blocking=True).float() / 255.0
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
                _optimizer_step(model, optimizer, scaler, ema)
                last_opt_step = ni
            sums += items.cpu() * imgs.shape[0]
            n_seen += imgs.shape[0]
            if cfg.progress:
                pbar.set_postfix(
                    {
                        n.split("_")[0]: f"{v:.3f}"
                        for n, v in zip(LOSS_NAMES, (sums / n_seen).tolist(), strict=True)
                    }
                )
        pbar.close()
        if last_ni is not None and last_opt_step < last_ni:
            _optimizer_step(model, optimizer, scaler, ema)  # flush: every epoch ends with an update
        train_s = time.perf_counter() - t_epoch

        do_val = cfg.val and ((epoch + 1) % max(cfg.val_interval, 1) == 0 or epoch + 1 >= cfg.epochs)
        metrics = _validate(ema.ema, cfg, device) if do_val else {}
        fitness = _fitness(metrics)
        is_best = fitness is not None and (best_fitness is None or fitness > best_fitness)
        if is_best:
            best_fitness = fitness
        epoch_s = time.perf_counter() - t_epoch
        wall_s += epoch_s
        epoch += 1
        epochs_this_call += 1

        if epoch == 1 and cfg.time_budget_min is not None and not cfg._resolved.get("epochs_from_budget"):
            fit = max(1, min(cfg.epochs, int(cfg.time_budget_min * 60 // epoch_s)))
            cfg._resolved["epochs_from_budget"] = {
                "budget_min": cfg.time_budget_min,
                "first_epoch_s": epoch_s,
                "max_epochs": cfg.epochs,
                "epochs": fit,
            }
            log.info(
                "time budget %.1f min, first epoch %.1f s: schedule fixed at %d epochs",
                cfg.time_budget_min,
                epoch_s,
                fit,
            )
            cfg.epochs = fit
            cfg.to_yaml(out / "config.yaml")

        row = {
            "epoch": epoch,
            "time_s": round(epoch_s, 2),
            "train_s": round(train_s, 2),
            "imgs_per_s": round(n_seen / max(train_s, 1e-9), 3),
            "lr": optimizer.param_groups[1]["lr"],
        }
        row.update(
            {
                f"train/{n}": float(v)
                for n, v in zip(LOSS_NAMES, (sums / max(n_seen, 1)).tolist(), strict=True)
            }
        )
        row.update({f"val/{k}": v for k, v in metrics.items()})
        rows.append(row)
        tmp_csv = csv_path.with_name(csv_path.name + ".tmp")
        pd.DataFrame(rows).to_csv(tmp_csv, index=False)
        os.replace(tmp_csv, csv_path)

        ckpt_out = {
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
            "wall_time_s": wall_s,
            **meta,
        }
        _atomic_save(ckpt_out, last_path)
        if is_best:
            _atomic_save(ckpt_out, best_path)
        log.info(
            "epoch %d/%d %.0f s (%.2f img/s) %s%s",
            epoch,
            cfg.epochs,
            epoch_s,
            row["imgs_per_s"],
            " ".join(f"{n}={row[f'train/{n}']:.3f}" for n in LOSS_NAMES),
            "".join(
                f" {k}={metrics[k]:.3f}" for k in ("box_map50", "mask_map50", "mask_map") if k in metrics
            ),
        )
        if stop_after_epochs is not None and epochs_this_call >= stop_after_epochs:
            break
    return best_path if best_path.is_file() else last_path


def _optimizer_step(model: nn.Module, optimizer, scaler, ema: ModelEMA) -> None:
    scaler.unscale_(optimizer)
    torch.nn.utils.clip_grad_norm_(model.parameters(), max_norm=10.0)
    scaler.step(optimizer)
    scaler.update()
    optimizer.zero_grad(set_to_none=True)
    ema.update(model)


# ---------------------------------------------------------------------------------------------- export
def checkpoint_to_weights(checkpoint: dict | str | Path) -> dict:
    """The weights-file payload (EMA state and metadata, see :mod:`sunkit.seg.weights`) of a checkpoint."""
    if not isinstance(checkpoint, dict):
        path = Path(checkpoint)
        if not path.is_file():
            raise DataFileError(f"{path}: checkpoint not found")
        checkpoint = torch.load(path, map_location="cpu", weights_only=True)
    cfg = checkpoint["config"]
    res = cfg.get("_resolved", {})
    classes = res.get("classes") or (cfg["classes"] if cfg.get("classes") is not None else [0, 1])
    return {
        "model_state": checkpoint["ema"],
        "variant": cfg["variant"],
        "scale": cfg.get("model_scale", "n"),
        "num_classes": len(classes),
        "classes": list(classes),
        "class_names": [CLASS_NAMES[c] for c in classes],
        "imgsz": int(cfg["imgsz"]),
        "train_config": cfg,
        "epochs": int(checkpoint["epoch"]),
        "wall_time_s": float(checkpoint["wall_time_s"]),
        "device": checkpoint.get("device", "unknown"),
        "metrics": dict(checkpoint.get("metrics") or {}),
        "sunkit_version": checkpoint.get("sunkit_version", sunkit.__version__),
        "git_revision": checkpoint.get("git_revision", "unknown"),
    }


def export_weights(checkpoint: str | Path, out_path: str | Path, *, max_mb: float = 12.0) -> Path:
    """Export a checkpoint's EMA weights in float16 with their metadata (a shippable weights file).

    Parameters
    ----------
    checkpoint : path
        ``last.pt`` or ``best.pt`` of a run.
    out_path : path
        Weights file to write (e.g. ``sunkit/weights/mbla-yolo.pt``).
    max_mb : float
        Refuse to leave a file larger than this (MiB).

    Returns
    -------
    Path
    """
    payload = checkpoint_to_weights(checkpoint)
    state = payload.pop("model_state")
    path = save_weights(state, out_path, meta=payload)
    size_mb = path.stat().st_size / 2**20
    if size_mb > max_mb:
        path.unlink()
        raise ModelError(f"{path}: exported weights are {size_mb:.1f} MiB, over the {max_mb} MiB limit")
    return path


# ---------------------------------------------------------------------------------------------- CLI
def parse_value(text: str):
    """A command-line field value read as YAML, with YAML 1.1's gap closed: ``1e-3`` is a float."""
    value = yaml.safe_load(text)
    if isinstance(value, str):
        try:
            return float(value)
        except ValueError:
            return value
    return value


def _parse_args(argv: Sequence[str] | None) -> tuple[argparse.Namespace, dict]:
    p = argparse.ArgumentParser(prog="python -m sunkit.seg.train", description=__doc__.splitlines()[0])
    p.add_argument("--config", help="YAML file of TrainConfig fields (flags override it)")
    p.add_argument("--export", metavar="PT", help="after training, export the best EMA weights (fp16) here")
    for f in dataclasses.fields(TrainConfig):
        if not f.name.startswith("_"):
            p.add_argument(
                f"--{f.name}", dest=f.name, default=None, help=f"TrainConfig.{f.name} (YAML value)"
            )
    ns = p.parse_args(argv)
    overrides = {}
    for f in dataclasses.fields(TrainConfig):
        v = getattr(ns, f.name, None)
        if v is not None:
            overrides[f.name] = parse_value(v)
    return ns, overrides


def main(argv: Sequence[str] | None = None) -> Path:
    """Command-line entry: ``python -m sunkit.seg.train --config FILE [--field VALUE ...] [--export PT]``."""
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    ns, overrides = _parse_args(argv)
    base = TrainConfig.from_yaml(ns.config).to_dict() if ns.config else {}
    base.update(overrides)
    cfg = TrainConfig.from_dict(base, where=ns.config or "command line")
    best = train(cfg)
    log.info("finished: %s", best)
    if ns.export:
        log.info("exported %s", export_weights(best, ns.export))
    return best


if __name__ == "__main__":
    main()
