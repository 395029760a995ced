"""``sunkit measure`` and ``sunkit evaluate``: measurement and agreement."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from sunkit.batch import DEFAULT_MASKS
from sunkit.cli.app import Fuse, MaskSource, Quiet, app, guarded


@app.command()
@guarded
def measure(
    samples_csv: Annotated[Path, typer.Argument(help="samples.csv manifest.")],
    out: Annotated[Path, typer.Option("--out", help="Output folder (views.csv, plants.csv).")],
    masks: Annotated[MaskSource, typer.Option("--masks", help="Label polygons (oracle) or the model.")] = MaskSource(DEFAULT_MASKS),
    weights: Annotated[Path | None, typer.Option("--weights", help="Model weights (default: shipped).")] = None,
    fuse: Annotated[Fuse, typer.Option(
        "--fuse", help="front (front-view diameter, side as fallback; most accurate), mean (the paper's "
        "phenotyping rule) or max (harvester safety margin).")] = Fuse.front,
    workers: Annotated[int, typer.Option("--workers", min=1, help="Parallel worker processes.")] = 1,
    scheduler: Annotated[str | None, typer.Option("--scheduler", help="Dask scheduler address.")] = None,
    resume: Annotated[bool, typer.Option("--resume", help="Skip captures already measured in OUT.")] = False,
    quiet: Quiet = False,
) -> None:
    """Measure disc diameter and rim thickness per capture and per plant."""
    from sunkit.batch import run_measure

    views, plants = run_measure(
        samples_csv, out, masks=masks.value, weights=weights, fuse=fuse.value, workers=workers,
        scheduler=scheduler, resume=resume, progress=not quiet,
    )
    failed = int((views["status"] != "ok").sum()) if len(views) else 0
    typer.echo(f"measured {len(views)} captures ({failed} failed), {len(plants)} plants -> {out}")
    if failed == len(views):  # nothing succeeded: the tables are written, the exit status says so
        typer.echo(f"sunkit: error: no capture of {samples_csv} could be measured (see {out}/views.csv)", err=True)
        raise typer.Exit(1)


@app.command()
@guarded
def evaluate(
    plants_csv: Annotated[Path, typer.Argument(help="plants.csv written by `sunkit measure`.")],
    measurements_csv: Annotated[Path, typer.Argument(help="Reference measurements.csv.")],
    out: Annotated[Path, typer.Option("--out", help="Output folder (metrics.csv, report.html).")],
) -> None:
    """Agreement of measured and reference values: overall and per size interval."""
    from sunkit.evaluation import evaluate_run

    metrics = evaluate_run(plants_csv, measurements_csv, out)
    overall = metrics[metrics["interval"] == "overall"]
    for r in overall.itertuples():
        typer.echo(f"{r.trait:9s} n={r.n:3d}  R2={r.r2:.4f}  MAE={r.mae:.2f} mm  RMSE={r.rmse:.2f} mm  MAPE={r.mape:.2f} %")
    typer.echo(f"wrote {Path(out) / 'metrics.csv'} and {Path(out) / 'report.html'}")
