"""``sunkit train``: training a segmentation model."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from sunkit.cli.app import app, guarded


@app.command()
@guarded
def train(
    config: Annotated[Path | None, typer.Option("--config", help="TrainConfig YAML.")] = None,
    data: Annotated[Path | None, typer.Option("--data", help="samples.csv with a split column.")] = None,
    variant: Annotated[str | None, typer.Option("--variant", help="Default: the config's, else mbla-yolo.")] = None,
    epochs: Annotated[int | None, typer.Option("--epochs", min=1)] = None,
    imgsz: Annotated[int | None, typer.Option("--imgsz", min=32)] = None,
    out: Annotated[Path | None, typer.Option("--out", help="Run folder.")] = None,
    resume: Annotated[bool, typer.Option("--resume", help="Continue the run in --out.")] = False,
) -> None:
    """Train a segmentation model (CPU or CUDA)."""
    from sunkit.seg.train import TrainConfig
    from sunkit.seg.train import train as run_train

    cfg = TrainConfig.from_yaml(config) if config else TrainConfig()
    overrides = {"data": data, "variant": variant, "epochs": epochs, "imgsz": imgsz, "out": out}
    cfg = cfg.replace(**{k: (str(v) if isinstance(v, Path) else v) for k, v in overrides.items() if v is not None},
                      resume=resume)
    path = run_train(cfg)
    typer.echo(f"wrote {path}")
