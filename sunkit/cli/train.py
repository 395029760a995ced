"""``sunkit train`` and ``sunkit ablation``: training segmentation models.

``sunkit train --config FILE [--FIELD VALUE ...] [--export PT]`` trains one model
(:func:`sunkit.seg.train.train`); every :class:`~sunkit.seg.train_config.TrainConfig` field,
augmentation fields included, can be set on the command line, its value read as YAML
(``--lr0 1e-3 --zoom 0.5 --classes [1]``).  ``sunkit ablation`` trains the paper's four variants with
one recipe (:func:`sunkit.seg.ablation.run_ablation`).
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Annotated

import typer
import yaml

from sunkit.cli.app import Quiet, app, guarded
from sunkit.errors import ValidationError

_EXTRA_ARGS = {"allow_extra_args": True, "ignore_unknown_options": True}


def parse_value(text: str):
    """A command-line field value read as YAML, with YAML 1.1's gap closed: ``1e-3`` is a float."""
    value = yaml.safe_load(text)
    if isinstance(value, str):
        try:
            return float(value)
        except ValueError:
            return value
    return value


def parse_field_options(args: list[str]) -> dict:
    """``--FIELD VALUE`` / ``--FIELD=VALUE`` pairs as ``{field: value}`` (dashes in names read as underscores).

    Raises
    ------
    ValidationError
        An argument that is not such a pair.
    """
    out, i = {}, 0
    while i < len(args):
        token = args[i]
        if not token.startswith("--") or len(token) == 2:
            raise ValidationError(f"unexpected argument {token!r}; expected --FIELD VALUE (a TrainConfig field)")
        name, sep, value = token[2:].partition("=")
        if not sep:
            if i + 1 >= len(args):
                raise ValidationError(f"--{name}: missing value")
            i += 1
            value = args[i]
        out[name.replace("-", "_")] = parse_value(value)
        i += 1
    return out


def parse_set_options(items: list[str]) -> dict:
    """``FIELD=VALUE`` items as ``{field: value}`` (values read as YAML).

    Raises
    ------
    ValidationError
        An item without ``=`` or without a field name.
    """
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise ValidationError(f"--set {item!r}: expected FIELD=VALUE")
        out[key] = parse_value(value)
    return out


def _log_progress() -> None:
    """Show the trainer's per-epoch log lines (INFO) under the default WARNING level."""
    for name in ("sunkit.seg.train", "sunkit.seg.ablation"):
        logger = logging.getLogger(name)
        if logger.getEffectiveLevel() > logging.INFO:
            logger.setLevel(logging.INFO)


@app.command(context_settings=_EXTRA_ARGS)
@guarded
def train(
    ctx: typer.Context,
    config: Annotated[Path | None, typer.Option("--config", help="TrainConfig YAML (flags override it).")] = None,
    data: Annotated[Path | None, typer.Option("--data", help="samples.csv with a split column.")] = None,
    variant: Annotated[str | None, typer.Option("--variant", help="Default: the config's, else mbla-yolo.")] = None,
    epochs: Annotated[int | None, typer.Option("--epochs", min=1)] = None,
    imgsz: Annotated[int | None, typer.Option("--imgsz", min=32)] = None,
    out: Annotated[Path | None, typer.Option("--out", help="Run folder.")] = None,
    resume: Annotated[
        bool | None, typer.Option("--resume/--no-resume", help="Continue the run in --out (default: the config's).")
    ] = None,
    export: Annotated[
        Path | None, typer.Option("--export", metavar="PT", help="After training, export the EMA weights (fp16) here.")
    ] = None,
) -> None:
    """Train a segmentation model (CPU or CUDA).

    Every other TrainConfig field (augmentation included): --FIELD VALUE, e.g. --lr0 1e-3 --zoom 0.5.
    """
    # the training modules load torch: imported when the command runs, so `sunkit --help` stays fast
    from sunkit.seg.train import train as run_train
    from sunkit.seg.train_config import TrainConfig
    from sunkit.seg.weights import export_weights

    given = {"data": data, "variant": variant, "epochs": epochs, "imgsz": imgsz, "out": out, "resume": resume}
    overrides = {k: (str(v) if isinstance(v, Path) else v) for k, v in given.items() if v is not None}
    overrides.update(parse_field_options(list(ctx.args)))
    base = TrainConfig.from_yaml(config).to_dict() if config else {}  # the file's own errors name the file
    cfg = TrainConfig.from_dict({**base, **overrides}, where="command line")
    _log_progress()
    path = run_train(cfg)
    typer.echo(f"wrote {path}")
    if export is not None:
        typer.echo(f"exported {export_weights(path, export)}")


@app.command()
@guarded
def ablation(
    samples_csv: Annotated[Path, typer.Argument(help="Training samples.csv (train rows; val rows select checkpoints).")],
    out: Annotated[Path, typer.Option("--out", help="Output folder: ablation.csv and one run folder per training.")],
    epochs: Annotated[int | None, typer.Option("--epochs", min=1, help="Default: 1 (a smoke recipe; a real run "
                                                "sets --epochs and --imgsz).")] = None,
    imgsz: Annotated[int | None, typer.Option("--imgsz", min=32, help="Default: 64.")] = None,
    batch: Annotated[int | None, typer.Option("--batch", min=1, help="Default: 4.")] = None,
    seed: Annotated[int | None, typer.Option("--seed")] = None,
    device: Annotated[str | None, typer.Option("--device")] = None,
    workers: Annotated[int | None, typer.Option("--workers", min=0)] = None,
    val: Annotated[bool | None, typer.Option("--val/--no-val", help="Validate every epoch and keep best.pt.")] = None,
    max_batches: Annotated[
        int | None, typer.Option("--max-batches", min=1, help="Debug: batches per epoch (default: all).")
    ] = None,
    time_budget_min: Annotated[float | None, typer.Option("--time-budget-min", help="Per-training time budget.")] = None,
    variant: Annotated[
        list[str] | None, typer.Option("--variant", help="A variant to train (repeat; default all four).")
    ] = None,
    combined: Annotated[bool, typer.Option("--combined", help="One two-class model per variant.")] = False,
    task: Annotated[str | None, typer.Option("--task", help="Train only this task's models: disc_surface or "
                                             "disc_edge (default both).")] = None,
    eval_csv: Annotated[Path | None, typer.Option("--eval-csv", help="Manifest to score (default SAMPLES_CSV).")] = None,
    eval_split: Annotated[str | None, typer.Option("--eval-split", help="Split to score; 'all': every row.")] = None,
    set_fields: Annotated[
        list[str] | None,
        typer.Option("--set", metavar="FIELD=VALUE",
                     help="A further TrainConfig field for every training (repeat), e.g. --set nbs=8 (YAML value)."),
    ] = None,
    quiet: Quiet = False,
) -> None:
    """The paper's ablation (Tables 2-3): four variants, one recipe, ours beside the paper's numbers."""
    # the training modules load torch: imported when the command runs, so `sunkit --help` stays fast
    from sunkit.seg import ablation as abl

    overrides = parse_set_options(set_fields or [])
    given = {"epochs": epochs, "imgsz": imgsz, "batch": batch, "seed": seed, "device": device, "workers": workers,
             "val": val}
    recipe = abl.AblationRecipe(**{k: v for k, v in given.items() if v is not None}, max_batches=max_batches,
                                time_budget_min=time_budget_min, overrides=overrides)
    kwargs = {}
    if variant:
        kwargs["variants"] = list(variant)
    if eval_split is not None:
        kwargs["eval_split"] = None if eval_split in ("", "all") else eval_split
    _log_progress()
    df = abl.run_ablation(samples_csv, out, recipe=recipe, single_task=not combined, task=task, eval_csv=eval_csv,
                          progress=not quiet, **kwargs)
    typer.echo(f"wrote {Path(out) / 'ablation.csv'}")
    typer.echo(df.to_string(index=False))
