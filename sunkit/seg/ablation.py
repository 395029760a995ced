"""The ablation of the paper's Tables 2-3: four variants, one recipe, P / R / mAP50 per class beside the paper's.

The paper trained separate single-task models (disc surface only, disc edge only); with
``single_task=True`` (default) each variant is trained twice, once per class, and the surface columns
come from the surface model, the edge columns from the edge model. ``single_task=False`` trains one
two-class model per variant.

Metrics are the **mask** P, R and mAP50 of :func:`sunkit.seg.val.validate` on the evaluation split,
using the weights the trainer selected (``best.pt``, or ``last.pt`` without validation). Parameters
and GFLOPs come from :func:`sunkit.seg.complexity.model_info` (fused, reference convention at 640 px,
as the paper reports) and the true 640x640 count of :mod:`sunkit.seg.complexity` (``gflops_true``).

Command line::

    sunkit ablation DATA/samples.csv --out runs/ablation --epochs 60 --imgsz 320 \
        [--set nbs=8 --set warmup_min_iters=30 ...]

writes ``runs/ablation/ablation.csv`` (one row per variant), ``recipe.yaml`` and one run folder per
training.
"""

from __future__ import annotations

import dataclasses
import logging
import os
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd
import yaml

from sunkit.errors import ValidationError
from sunkit.io import CLASS_NAMES
from sunkit.seg import complexity
from sunkit.seg.model import list_variants
from sunkit.seg.train import train
from sunkit.seg.train_config import TrainConfig
from sunkit.seg.val import validate
from sunkit.seg.weights import load_weights

__all__ = ["ABLATION_VARIANTS", "PAPER_TABLE", "AblationRecipe", "run_ablation"]

logger = logging.getLogger(__name__)

#: Variants in the paper's table order.
ABLATION_VARIANTS = ("yolo11n-seg", "yolo11n-seg-ckmb", "yolo11n-seg-ladh", "mbla-yolo")

#: The paper's Tables 2-3. MBLA-YOLO's P and R are derived there from the
#: stated gains over the baseline (marked approximate); its mAP50 values are stated directly.
PAPER_TABLE = {
    "yolo11n-seg": {"edge_P": 0.961, "edge_R": 0.939, "edge_map50": 0.960, "surface_P": 0.967,
                    "surface_R": 0.946, "surface_map50": 0.971, "params_M": 2.83, "gflops": 10.2},
    "yolo11n-seg-ckmb": {"edge_P": 0.984, "edge_R": 0.945, "edge_map50": 0.972, "surface_P": 0.987,
                         "surface_R": 0.951, "surface_map50": 0.978, "params_M": 3.12, "gflops": 10.0},
    "yolo11n-seg-ladh": {"edge_P": 0.988, "edge_R": 0.953, "edge_map50": 0.978, "surface_P": 0.990,
                         "surface_R": 0.958, "surface_map50": 0.983, "params_M": 2.40, "gflops": 8.6},
    "mbla-yolo": {"edge_P": 0.992, "edge_R": 0.961, "edge_map50": 0.988, "surface_P": 0.993,
                  "surface_R": 0.964, "surface_map50": 0.986, "params_M": 2.69, "gflops": 8.4},
}
_PREFIX = {0: "surface", 1: "edge"}


@dataclass(frozen=True)
class AblationRecipe:
    """One training recipe shared by every variant of the ablation.

    The defaults are a tiny smoke recipe (1 epoch at 64 px, 2 batches); a real run sets at least
    ``epochs`` and ``imgsz``.

    Parameters
    ----------
    epochs, imgsz, batch, seed : int
        Passed to :class:`sunkit.seg.train_config.TrainConfig`.
    device : str
        ``cpu`` or ``cuda``.
    workers : int
        Data-loading processes.
    val : bool
        Validate every epoch (and select ``best.pt`` by fitness).
    max_batches : int or None
        Debug: batches per epoch.
    time_budget_min : float or None
        Per-training time budget (see TrainConfig).
    overrides : dict
        Further TrainConfig fields, identical for every variant (augmentation fields by their own
        names, e.g. ``zoom``).
    """

    epochs: int = 1
    imgsz: int = 64
    batch: int = 4
    seed: int = 0
    device: str = "cpu"
    workers: int = 0
    val: bool = False
    max_batches: int | None = 2
    time_budget_min: float | None = None
    overrides: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        """Plain dict of the fields."""
        return dataclasses.asdict(self)

    def train_config(self, *, data: str, variant: str, out: str, classes: list[int] | None,
                     progress: bool) -> TrainConfig:
        """The :class:`~sunkit.seg.train_config.TrainConfig` of one training of the ablation."""
        values = dict(data=data, variant=variant, out=out, classes=classes, epochs=self.epochs, imgsz=self.imgsz,
                      batch=self.batch, seed=self.seed, device=self.device, workers=self.workers, val=self.val,
                      max_batches=self.max_batches, time_budget_min=self.time_budget_min, progress=progress)
        values.update(self.overrides)
        return TrainConfig.from_dict(values, where="ablation recipe")


def _train_and_score(recipe, *, data, eval_csv, eval_split, variant, out, classes, progress) -> tuple[dict, dict]:
    cfg = recipe.train_config(data=data, variant=variant, out=out, classes=classes, progress=progress)
    t0 = time.perf_counter()
    ckpt = train(cfg)
    wall = time.perf_counter() - t0
    model, meta = load_weights(ckpt)
    metrics = validate(model, eval_csv, split=eval_split, imgsz=recipe.imgsz, batch=2 * recipe.batch,
                       device=recipe.device, classes=meta["classes"])
    return metrics, {"checkpoint": str(ckpt), "wall_s": wall, "epochs": int(meta["epochs"])}


def run_ablation(
    samples_csv: str | os.PathLike[str],
    out_dir: str | os.PathLike[str],
    *,
    recipe: AblationRecipe | None = None,
    variants: Sequence[str] = ABLATION_VARIANTS,
    single_task: bool = True,
    task: str | None = None,
    eval_csv: str | os.PathLike[str] | None = None,
    eval_split: str | None = "val",
    true_gflops: bool = True,
    progress: bool = True,
) -> pd.DataFrame:
    """Train the ablation variants with one recipe and tabulate ours beside the paper's numbers.

    Parameters
    ----------
    samples_csv : path
        Training manifest (``train`` rows train, ``val`` rows select checkpoints when ``recipe.val``).
    out_dir : path
        Output folder: ``ablation.csv`` and one run folder per training (``<variant>/<task>``).
    recipe : AblationRecipe, optional
        Training recipe; default the tiny smoke recipe.
    variants : sequence of str
        Variants to train (default all four, in the paper's order).
    single_task : bool
        One model per class (as the paper) or one two-class model per variant.
    task : {"disc_surface", "disc_edge"} or None
        With ``single_task``, train only this task's model (e.g. the disc edge on side-view zoom
        crops, the data the edge model is trained on); the other task's columns are NaN. None: both.
    eval_csv : path, optional
        Manifest to evaluate on (default ``samples_csv``).
    eval_split : str or None
        Split of ``eval_csv`` to evaluate on (None: every labelled row).
    true_gflops : bool
        Also count GFLOPs on a true 640x640 input (``gflops_true``; a full-size forward per variant).
    progress : bool
        Progress bars of the trainings.

    Returns
    -------
    pandas.DataFrame
        One row per variant: ``variant``, ours ``surface_P, surface_R, surface_map50, edge_P, edge_R,
        edge_map50`` (mask metrics), ``params_M`` (fused), ``gflops`` (fused, reference convention,
        640 px), ``gflops_true`` (counted on a true 640x640 input), then the paper's ``paper_*`` columns, ``epochs``, ``train_wall_s``,
        ``imgsz``, ``single_task``. Also written to ``out_dir/ablation.csv``.
    """
    recipe = recipe or AblationRecipe()
    unknown = [v for v in variants if v not in list_variants()]
    if unknown:
        raise ValidationError(f"variants: unknown {unknown}; expected some of {list_variants()}")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    data = str(Path(samples_csv).resolve())
    eval_csv = data if eval_csv is None else str(Path(eval_csv).resolve())
    if task is not None and (not single_task or task not in CLASS_NAMES):
        raise ValidationError(f"task: expected one of {list(CLASS_NAMES)} with single_task, got {task!r}")
    tasks = ([[CLASS_NAMES.index(task)]] if task else [[0], [1]]) if single_task else [None]
    nc = 1 if single_task else len(CLASS_NAMES)
    rows = []
    for variant in variants:
        row: dict = {"variant": variant, **{f"{_PREFIX[c]}_{k}": float("nan") for c in range(len(CLASS_NAMES))
                                            for k in ("P", "R", "map50")}}
        wall, epochs = 0.0, []
        for classes in tasks:
            name = "both" if classes is None else CLASS_NAMES[classes[0]]
            logger.info("ablation: training %s (%s)", variant, name)
            metrics, info = _train_and_score(recipe, data=data, eval_csv=eval_csv, eval_split=eval_split,
                                             variant=variant, out=str(out / variant / name), classes=classes,
                                             progress=progress)
            wall += info["wall_s"]
            epochs.append(info["epochs"])
            for c in classes if classes is not None else range(len(CLASS_NAMES)):
                for k in ("P", "R", "map50"):
                    row[f"{_PREFIX[c]}_{k}"] = metrics.get(f"mask_{k}_{CLASS_NAMES[c]}", float("nan"))
        info_ref = complexity.model_info(variant, num_classes=nc, imgsz=640)
        row["params_M"] = info_ref["params_fused"] / 1e6
        row["gflops"] = info_ref["gflops_fused"]
        if true_gflops:
            true_count = getattr(complexity, "model_info_true", None) or complexity.model_info_full
            row["gflops_true"] = true_count(variant, num_classes=nc, imgsz=640)["gflops_fused"]
        row.update({f"paper_{k}": v for k, v in PAPER_TABLE[variant].items()})
        row.update({"epochs": max(epochs), "train_wall_s": round(wall, 1), "imgsz": recipe.imgsz,
                    "single_task": bool(single_task)})
        rows.append(row)
    order = ["variant", "surface_P", "surface_R", "surface_map50", "edge_P", "edge_R", "edge_map50",
             "params_M", "gflops", "gflops_true"]
    df = pd.DataFrame(rows)
    df = df[[c for c in order if c in df.columns] + [c for c in df.columns if c not in order]]
    df.to_csv(out / "ablation.csv", index=False, float_format="%.4f")
    (out / "recipe.yaml").write_text(_recipe_yaml(recipe, single_task, eval_csv, eval_split, task))
    return df


def _recipe_yaml(recipe: AblationRecipe, single_task: bool, eval_csv: str, eval_split: str | None,
                 task: str | None = None) -> str:
    doc = {"recipe": recipe.to_dict(), "single_task": single_task, "eval_csv": eval_csv, "eval_split": eval_split}
    if task is not None:
        doc["task"] = task
    return yaml.safe_dump(doc, sort_keys=False)
