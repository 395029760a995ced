"""What a training run resolves from its config and data: a frozen :class:`ResolvedTraining` record.

The config (:class:`sunkit.seg.train_config.TrainConfig`) says what was asked for; this record says
what the run did with it: the optimizer the ``auto`` rule chose, the epoch count a time budget fixed,
whether validation ran, the dataset size and the batches per epoch, the hash of the initial weights.
It is saved beside the config in every checkpoint (key ``resolved``) and in the run folder
(``resolved.yaml``); a resumed run keeps its choices (optimizer, epochs, initial weights) from it.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

from sunkit.errors import ModelError
from sunkit.io import CLASS_NAMES
from sunkit.seg.train_config import LEGACY_RESOLVED_KEY, TrainConfig, write_yaml

__all__ = ["ResolvedTraining", "resolve_training", "fit_epochs_to_budget", "choose_optimizer"]

#: Above this many iterations the ``auto`` rule picks SGD instead of AdamW.
AUTO_SGD_ITERATIONS = 10_000


@dataclass(frozen=True)
class ResolvedTraining:
    """The values a training run derived from its config and its data.

    Parameters
    ----------
    optimizer : str
        ``AdamW`` or ``SGD``: the config's choice, or what ``auto`` resolved to.
    lr0, momentum, warmup_bias_lr : float
        The learning rate, momentum (Adam beta1) and warm-up bias learning rate in use (``auto``
        sets its own; otherwise the config's).
    auto_iterations : int or None
        The iteration count the ``auto`` rule decided on (``ceil(n_train / max(batch, 64)) * epochs``);
        None when the config named the optimizer.
    epochs : int
        Length of the schedule: the config's ``epochs``, or the count fitted to ``time_budget_min``.
    first_epoch_s : float or None
        Duration of the first epoch (s) the time budget was fitted to; None without a budget, and
        until the first epoch ends.
    val : bool
        Whether the run validates (False when the data has no labelled ``val`` rows).
    num_classes : int
        Output classes of the model.
    classes : tuple of int
        Dataset class of each output class.
    class_names : tuple of str
        Names of ``classes``.
    n_train : int
        Training images.
    batches_per_epoch : int
        Batches of one epoch (after ``max_batches``).
    accumulate : int
        Batches whose gradients one optimizer step sums after the warm-up (``round(nbs / batch)``).
    weight_decay_scaled : float
        Weight decay of the decayed parameter group (``weight_decay * batch * accumulate / nbs``).
    warmup_iterations : int
        Warm-up length in iterations (-1: no warm-up).
    init_weights_sha256 : str or None
        sha256 of ``init_weights`` when the run started from them.
    """

    optimizer: str
    lr0: float
    momentum: float
    warmup_bias_lr: float
    auto_iterations: int | None
    epochs: int
    first_epoch_s: float | None
    val: bool
    num_classes: int
    classes: tuple[int, ...]
    class_names: tuple[str, ...]
    n_train: int
    batches_per_epoch: int
    accumulate: int
    weight_decay_scaled: float
    warmup_iterations: int
    init_weights_sha256: str | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "classes", tuple(int(c) for c in self.classes))
        object.__setattr__(self, "class_names", tuple(str(c) for c in self.class_names))

    def to_dict(self) -> dict:
        """Plain dict of the fields (lists for the tuples), YAML-safe."""
        values = dataclasses.asdict(self)
        values["classes"], values["class_names"] = list(self.classes), list(self.class_names)
        return values

    @classmethod
    def from_dict(cls, values: dict) -> ResolvedTraining:
        """The record from :meth:`to_dict`'s mapping."""
        return cls(**values)

    def to_yaml(self, path: str | Path) -> Path:
        """Write the fields as YAML (atomically); returns ``path``."""
        return write_yaml(path, self.to_dict())

    @classmethod
    def from_checkpoint(cls, checkpoint: dict, *, where: str = "checkpoint") -> ResolvedTraining:
        """The record saved in a checkpoint of :func:`sunkit.seg.train.train`.

        A checkpoint whose flat ``config`` holds the resolved values itself (``_resolved``, with the
        optimizer, learning rate, momentum and epoch count already written into the config) is
        read too.

        Raises
        ------
        ModelError
            The checkpoint holds neither form.
        """
        if "resolved" in checkpoint:
            return cls.from_dict(checkpoint["resolved"])
        config = checkpoint.get("config")
        if not isinstance(config, dict) or not isinstance(config.get(LEGACY_RESOLVED_KEY), dict):
            raise ModelError(f"{where}: no resolved training values (neither 'resolved' nor config._resolved)")
        res = config[LEGACY_RESOLVED_KEY]
        cfg = TrainConfig.from_dict(config, where=where)
        auto = res.get("optimizer_auto") or {}
        budget = res.get("epochs_from_budget") or {}
        try:
            return cls(
                optimizer=cfg.optimizer, lr0=cfg.lr0, momentum=cfg.momentum, warmup_bias_lr=cfg.warmup_bias_lr,
                auto_iterations=auto.get("iterations"), epochs=cfg.epochs, first_epoch_s=budget.get("first_epoch_s"),
                val=cfg.val, num_classes=res["num_classes"], classes=res["classes"], class_names=res["class_names"],
                n_train=res["n_train"], batches_per_epoch=res["batches_per_epoch"], accumulate=res["accumulate"],
                weight_decay_scaled=res["weight_decay_scaled"], warmup_iterations=res["warmup_iterations"],
                init_weights_sha256=res.get("init_weights_sha256"),
            )
        except KeyError as e:
            raise ModelError(f"{where}: config._resolved lacks {e.args[0]!r}") from None


def choose_optimizer(cfg: TrainConfig, n_train: int, num_classes: int) -> tuple[str, float, float, float, int | None]:
    """The optimizer of a run: ``(name, lr0, momentum, warmup_bias_lr, auto_iterations)``.

    Under ``optimizer='auto'`` the reference rule: SGD (lr 0.01, momentum 0.9) beyond 10,000
    iterations of the nominal batch, else AdamW with ``lr0 = 0.002 * 5 / (4 + num_classes)`` and
    momentum 0.9; both without a warm-up bias learning rate.  Otherwise the config's values.
    """
    if cfg.optimizer != "auto":
        return cfg.optimizer, cfg.lr0, cfg.momentum, cfg.warmup_bias_lr, None
    iterations = math.ceil(n_train / max(cfg.batch, 64)) * cfg.epochs
    if iterations > AUTO_SGD_ITERATIONS:
        return "SGD", 0.01, 0.9, 0.0, iterations
    return "AdamW", round(0.002 * 5 / (4 + num_classes), 6), 0.9, 0.0, iterations


def resolve_training(
    cfg: TrainConfig,
    *,
    n_train: int,
    val: bool,
    init_weights_sha256: str | None = None,
    previous: ResolvedTraining | None = None,
) -> ResolvedTraining:
    """Resolve a run's values before its first epoch (of this call).

    Parameters
    ----------
    cfg : TrainConfig
        The run's config.
    n_train : int
        Training images.
    val : bool
        Whether the data allows validation (``cfg.val`` and labelled ``val`` rows).
    init_weights_sha256 : str, optional
        Hash of the initial weights of a fresh run.
    previous : ResolvedTraining, optional
        The record of the checkpoint a resumed run continues: its optimizer, learning rate,
        momentum, epoch count and initial-weights hash are kept.

    Returns
    -------
    ResolvedTraining
    """
    classes = list(cfg.classes) if cfg.classes is not None else list(range(len(CLASS_NAMES)))
    nb = math.ceil(n_train / cfg.batch)
    if cfg.max_batches is not None:
        nb = min(nb, int(cfg.max_batches))
    if previous is None:
        optimizer, lr0, momentum, warmup_bias_lr, auto_iterations = choose_optimizer(cfg, n_train, len(classes))
        epochs, first_epoch_s = cfg.epochs, None
    else:
        optimizer, lr0, momentum, warmup_bias_lr, auto_iterations = (
            previous.optimizer, previous.lr0, previous.momentum, previous.warmup_bias_lr, previous.auto_iterations)
        epochs, first_epoch_s = previous.epochs, previous.first_epoch_s
        init_weights_sha256 = previous.init_weights_sha256
    accumulate = max(round(cfg.nbs / cfg.batch), 1)
    return ResolvedTraining(
        optimizer=optimizer,
        lr0=lr0,
        momentum=momentum,
        warmup_bias_lr=warmup_bias_lr,
        auto_iterations=auto_iterations,
        epochs=epochs,
        first_epoch_s=first_epoch_s,
        val=val,
        num_classes=len(classes),
        classes=tuple(classes),
        class_names=tuple(CLASS_NAMES[c] for c in classes),
        n_train=n_train,
        batches_per_epoch=nb,
        accumulate=accumulate,
        weight_decay_scaled=cfg.weight_decay * cfg.batch * accumulate / cfg.nbs,
        warmup_iterations=max(round(cfg.warmup_epochs * nb), cfg.warmup_min_iters) if cfg.warmup_epochs > 0 else -1,
        init_weights_sha256=init_weights_sha256,
    )


def fit_epochs_to_budget(res: ResolvedTraining, budget_min: float, first_epoch_s: float) -> ResolvedTraining:
    """The record with the epoch count fitted to a time budget after the first epoch.

    ``epochs = max(1, min(res.epochs, budget_min * 60 // first_epoch_s))``.
    """
    fit = max(1, min(res.epochs, int(budget_min * 60 // first_epoch_s)))
    return dataclasses.replace(res, epochs=fit, first_epoch_s=first_epoch_s)
