"""The settings of a training run: a frozen :class:`TrainConfig` that nests an :class:`AugmentConfig`.

A config is never changed once built; what a run derives from it (the optimizer chosen under
``auto``, the epoch count fitted to a time budget, ...) is a separate record,
:class:`sunkit.seg.resolved.ResolvedTraining`.

YAML files and the ``config`` dict inside checkpoints come in two forms, and both load:

- nested (what :meth:`TrainConfig.to_dict` and :meth:`TrainConfig.to_yaml` write): the augmentation
  strengths under one ``augment:`` mapping;
- flat (the recipes under ``sunkit/weights/*.train.yaml``): the augmentation fields
  (``mosaic``, ``zoom``, ``blur``, ...) at the top level beside the other fields.  A flat mapping
  may also hold ``_resolved``, the record of resolved values that older checkpoints stored inside
  their config; :meth:`TrainConfig.from_dict` ignores it
  (:meth:`sunkit.seg.resolved.ResolvedTraining.from_checkpoint` reads it).
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from sunkit.errors import DataFileError, ValidationError
from sunkit.io import CLASS_NAMES
from sunkit.seg.augment import AugmentConfig

__all__ = ["TrainConfig", "AUGMENT_FIELDS", "LEGACY_RESOLVED_KEY", "write_yaml"]

#: Names of the augmentation fields, accepted at the top level of a flat config mapping.
AUGMENT_FIELDS = tuple(f.name for f in dataclasses.fields(AugmentConfig))

#: Key of the resolved-values record inside the flat config dict of older checkpoints.
LEGACY_RESOLVED_KEY = "_resolved"


def write_yaml(path: str | Path, values: dict) -> Path:
    """Write ``values`` as YAML to ``path`` atomically (a temporary file, then a rename); returns ``path``."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(yaml.safe_dump(values, sort_keys=False))
    os.replace(tmp, path)
    return path


@dataclass(frozen=True)
class TrainConfig:
    """Everything a training run depends on; saved inside every checkpoint.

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
        Run folder: ``last.pt``, ``best.pt``, ``results.csv``, ``config.yaml``, ``resolved.yaml``.
    workers : int
        Data-loading processes (0 loads in the main process).
    seed : int
        Seed of the initial weights, the shuffle and the augmentation.
    device : str
        ``cpu``, ``cuda`` or ``cuda:N``.
    resume : bool
        Continue the run in ``out`` from ``last.pt`` (its saved config wins, except ``device``,
        ``workers``, ``threads``, ``progress``).
    classes : tuple of int or None
        Dataset classes to train (``(0,)`` disc surface only, ``(1,)`` disc edge only); None: both.
    close_mosaic : int
        Train the last this many epochs without mosaic.
    cos_lr : bool
        Cosine instead of linear learning-rate decay.
    optimizer : str
        ``auto`` (the reference rule: AdamW for small sets, SGD beyond 10k iterations), ``AdamW`` or ``SGD``.
    lr0, lrf : float
        Initial learning rate (ignored under ``auto``) and final fraction of it.
    momentum, weight_decay : float
        SGD momentum / Adam beta1 (ignored under ``auto``) and the weight decay (scaled by
        ``batch * accumulate / nbs``).
    warmup_epochs, warmup_momentum, warmup_bias_lr : float
        Warm-up length in epochs, starting momentum and bias learning rate (0 under ``auto``).
    warmup_min_iters : int
        The warm-up lasts at least this many iterations (the reference uses 100).
    nbs : int
        Nominal batch size: gradients are accumulated over ``round(nbs / batch)`` batches.
    box, cls, dfl : float
        Loss gains (the mask loss uses ``box``).
    augment : AugmentConfig
        Augmentation strengths: mosaic, affine, HSV, flips, the head-centred zoom crops of a
        two-pass predictor (weights trained with ``augment.zoom > 0`` make
        :func:`sunkit.seg.predict.load_predictor` default to the two-pass prediction) and the
        photometric shifts.
    amp : bool
        Mixed precision; only ever used on CUDA.
    threads : int
        torch threads of the main process.
    cache : bool
        Keep decoded, resized training images in memory.
    val : bool
        Validate the EMA model after every epoch (``sunkit.seg.val.validate``); a run without
        labelled ``val`` rows trains without validation (recorded in the resolved values).
    val_max_images : int or None
        Validate on at most this many images of the ``val`` split.
    val_interval : int
        Validate every this many epochs (and always after the last one).
    time_budget_min : float or None
        Fix the epoch count after the first epoch so the run fits this many minutes (capped by
        ``epochs``); the fitted count is saved in the resolved values, so a resumed run keeps it.
    max_batches : int or None
        Cap the batches of an epoch.  Every epoch draws its own shuffle, so a capped epoch is a fresh
        random subset of the training set: short epochs (frequent checkpoints and validation) on
        a slow machine.
    progress : bool
        Show a progress bar with the losses.
    init_weights : str or None
        Start from these weights (a ``sunkit/weights`` file or a checkpoint; same variant and class
        count) instead of a random initialisation: a fine-tuning run. ``"shipped"`` names the shipped
        two-class weights, ``"shipped-edge"`` the shipped disc-edge model. The file's sha256 is recorded.
    init_classes : tuple of int or None
        With ``init_weights`` of more output classes than this run trains: the init model's output
        classes whose class-prediction rows start this run's classes (``(1,)`` starts a disc-edge-only
        model from a two-class model's edge class); every other tensor is copied whole.
    skip_empty_masks : bool
        Leave positives whose mask vanishes at prototype resolution out of the mask loss
        (see :class:`sunkit.seg.loss.SegmentationLoss`).
    mask_boundary_weight : float
        Extra weight of the ground truth's boundary pixels in the mask loss (0: the plain loss;
        see :class:`sunkit.seg.loss.SegmentationLoss`).
    mask_profile_weight : float
        Weight of the band width-profile term of the mask loss (0: the plain loss; see
        :class:`sunkit.seg.loss.SegmentationLoss`).
    proto_skip : bool
        Build the model with prototypes that also read the stride-4 features
        (:func:`sunkit.seg.model.build_model`); with ``init_weights`` of a model without them, the
        skip starts at zero (the init model's outputs).
    depth_channel : bool
        Train a four-channel model: each image's depth (its ``samples.csv`` row's ``depth`` and
        ``intrinsics``) becomes a fourth input channel (:mod:`sunkit.seg.depth_channel`). With
        3-channel ``init_weights`` the first convolution's depth weights start at zero, so the run
        starts from exactly the init model's outputs.
    save_period : int or None
        Also export the EMA weights every this many epochs as a weights file
        ``<out>/epoch<NNN>.pt`` (snapshots to average, :func:`sunkit.seg.weights.save_average`);
        None: only ``last.pt`` / ``best.pt``.

    Notes
    -----
    Sequences given for ``classes`` and ``init_classes`` are stored as tuples and a mapping given
    for ``augment`` becomes an :class:`AugmentConfig`, so the config cannot change after it is built.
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
    classes: tuple[int, ...] | None = None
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
    augment: AugmentConfig = field(default_factory=AugmentConfig)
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
    init_classes: tuple[int, ...] | None = None
    skip_empty_masks: bool = False
    mask_boundary_weight: float = 0.0
    mask_profile_weight: float = 0.0
    proto_skip: bool = False
    depth_channel: bool = False
    save_period: int | None = None

    def __post_init__(self) -> None:
        for name in ("classes", "init_classes"):
            value = getattr(self, name)
            if value is not None and not isinstance(value, tuple):
                object.__setattr__(self, name, tuple(value))
        if isinstance(self.augment, dict):
            object.__setattr__(self, "augment", _augment_from_dict(self.augment, where="TrainConfig"))

    # ------------------------------------------------------------------------------------ dict / YAML
    def to_dict(self) -> dict:
        """Plain nested dict of the fields (``augment`` a mapping, class lists as lists), YAML-safe."""
        values = dataclasses.asdict(self)
        for name in ("classes", "init_classes"):
            if values[name] is not None:
                values[name] = list(values[name])
        return values

    @classmethod
    def from_dict(cls, values: dict, *, where: str = "config") -> TrainConfig:
        """Build and validate a config from a nested or flat mapping.

        Parameters
        ----------
        values : dict
            TrainConfig fields; the augmentation fields either under ``augment`` or at the top level
            (a flat key wins over the same key under ``augment``).  A top-level ``_resolved`` (older
            checkpoints) is ignored.
        where : str
            Names the source in error messages.

        Raises
        ------
        ValidationError
            Unknown keys, or a field out of range (see :meth:`validate`).
        """
        values = {k: v for k, v in values.items() if k != LEGACY_RESOLVED_KEY}
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(values) - names - set(AUGMENT_FIELDS))
        if unknown:
            raise ValidationError(
                f"{where}: unknown field(s) {', '.join(unknown)}; expected some of "
                f"{sorted(names | set(AUGMENT_FIELDS))}"
            )
        augment = values.pop("augment", None)
        if augment is None:
            augment = {}
        elif isinstance(augment, AugmentConfig):
            augment = dataclasses.asdict(augment)
        elif not isinstance(augment, dict):
            raise ValidationError(f"{where}: field augment expected a mapping of AugmentConfig fields, "
                                  f"got {type(augment).__name__}")
        augment = {**augment, **{k: values.pop(k) for k in AUGMENT_FIELDS if k in values}}
        cfg = cls(**values, augment=_augment_from_dict(augment, where=where))
        cfg.validate(where=where)
        return cfg

    def replace(self, **changes) -> TrainConfig:
        """A validated copy with some fields changed.

        Augmentation fields may be named directly (``replace(zoom=0.5)`` changes ``augment.zoom``);
        unknown names raise :class:`ValidationError`.
        """
        values = self.to_dict()
        values.update(changes)
        return TrainConfig.from_dict(values, where="TrainConfig.replace")

    @classmethod
    def from_yaml(cls, path: str | Path) -> TrainConfig:
        """Read a YAML file of fields (nested or flat, see :meth:`from_dict`)."""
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
        """Write the fields as nested YAML (atomically); returns ``path``."""
        return write_yaml(path, self.to_dict())

    # ------------------------------------------------------------------------------------ validation
    def validate(self, *, where: str = "config") -> None:
        """Check ranges; raises :class:`ValidationError` naming the field."""

        def bad(name: str, expected: str, value=dataclasses.MISSING) -> ValidationError:
            got = getattr(self, name) if value is dataclasses.MISSING else value
            return ValidationError(f"{where}: field {name} expected {expected}, got {got!r}")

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
        if self.save_period is not None and self.save_period < 1:
            raise bad("save_period", "an integer >= 1 or null")
        if self.close_mosaic < 0:
            raise bad("close_mosaic", "an integer >= 0")
        if self.time_budget_min is not None and self.time_budget_min <= 0:
            raise bad("time_budget_min", "a positive number of minutes or null")
        aug = self.augment
        if not 0.0 <= aug.zoom <= 1.0:
            raise bad("zoom", "a probability in [0, 1]", aug.zoom)
        if not 0.0 < aug.zoom_min <= aug.zoom_max:
            raise bad("zoom_min", "a positive number <= zoom_max", aug.zoom_min)
        if not 0.0 <= aug.zoom_jitter < 0.5:
            raise bad("zoom_jitter", "a fraction in [0, 0.5)", aug.zoom_jitter)
        if not 0.0 <= aug.blur <= 1.0:
            raise bad("blur", "a probability in [0, 1]", aug.blur)
        for name in ("white_balance", "noise"):
            if not getattr(aug, name) >= 0.0:
                raise bad(name, "a number >= 0", getattr(aug, name))


def _augment_from_dict(values: dict, *, where: str) -> AugmentConfig:
    unknown = sorted(set(values) - set(AUGMENT_FIELDS))
    if unknown:
        raise ValidationError(f"{where}: unknown augment field(s) {', '.join(unknown)}; "
                              f"expected some of {list(AUGMENT_FIELDS)}")
    return AugmentConfig(**values)
