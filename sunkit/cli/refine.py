"""``sunkit refine cache`` and ``sunkit refine train``: data for, and training of, the edge refiner."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from sunkit.cli.app import Quiet, app, guarded

refine_app = typer.Typer(help="The second-stage disc-edge refiner: build its training data and train it.",
                         no_args_is_help=True)
app.add_typer(refine_app, name="refine")


@refine_app.command("cache")
@guarded
def cache(
    samples_csv: Annotated[Path, typer.Argument(help="Labelled samples.csv, on scenes the weights never trained on.")],
    out: Annotated[Path, typer.Option("--out", help="Cache file (.npz) to write.")],
    weights: Annotated[Path | None, typer.Option("--weights", help="Segmentation weights (default: shipped).")] = None,
    size: Annotated[int, typer.Option("--size", min=32, help="Side of the refiner input (px).")] = 192,
    threads: Annotated[int | None, typer.Option("--threads", min=1, help="Torch CPU threads.")] = None,
    quiet: Quiet = False,
) -> None:
    """Run the deployed predictor on labelled scenes and store refiner examples."""
    # heavy (torch): only when the command runs
    from sunkit.seg.predict import load_predictor
    from sunkit.seg.refine import build_cache
    from sunkit.seg.weights import DEFAULT_WEIGHTS

    weights = Path(DEFAULT_WEIGHTS if weights is None else weights)
    path = build_cache(samples_csv, out, load_predictor(weights), weights=weights, size=size, threads=threads,
                       progress=not quiet)
    typer.echo(str(path))


@refine_app.command("train")
@guarded
def train(
    caches: Annotated[list[Path], typer.Argument(help="One or more caches from `sunkit refine cache`.")],
    out: Annotated[Path, typer.Option("--out", help="Refiner file to write.")],
    epochs: Annotated[int, typer.Option("--epochs", min=1)] = 30,
    batch: Annotated[int, typer.Option("--batch", min=1)] = 16,
    lr: Annotated[float, typer.Option("--lr")] = 2e-3,
    width: Annotated[int, typer.Option("--width", min=1)] = 12,
    seed: Annotated[int, typer.Option("--seed")] = 0,
    dice: Annotated[str, typer.Option("--dice", help="Overlap term over the 'batch' or per 'sample'.")] = "batch",
    fp_weight: Annotated[
        float, typer.Option("--fp-weight", help="Tversky weight of false positives (0.5: Dice).")
    ] = 0.5,
    threads: Annotated[int | None, typer.Option("--threads", min=1, help="Torch CPU threads.")] = None,
    log: Annotated[Path | None, typer.Option("--log", help="Append one JSON line per epoch to this file.")] = None,
) -> None:
    """Train an edge refiner on one or more caches; prints the last epoch's log row (JSON)."""
    from sunkit.seg.refine import train_refiner  # heavy (torch): only when the command runs

    row = train_refiner([str(c) for c in caches], out, epochs=epochs, batch=batch, lr=lr, width=width, seed=seed,
                        threads=threads, dice=dice, fp_weight=fp_weight, log=log)
    typer.echo(json.dumps(row))
