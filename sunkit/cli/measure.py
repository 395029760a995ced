"""``sunkit measure`` and ``sunkit evaluate``: measurement and agreement."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from sunkit.batch import DEFAULT_MASKS
from sunkit.cli.app import Fuse, MaskSource, Quiet, app, guarded
from sunkit.cli.seg_options import (
    Backend,
    CentreLook,
    CentreLookDeg,
    Conf,
    Device,
    EdgeCropFlip,
    EdgeCropFusion,
    EdgeCropScales,
    EdgeWeights,
    EdgeWithMain,
    FlipTta,
    JoinSameHead,
    MaskThreshold,
    RechooseAmbiguous,
    RechooseAmbiguousSide,
    Refiner,
    ResolveIndistinct,
    Target,
    Zoom,
    ZoomMarginVariants,
    predict_config,
)


@app.command()
@guarded
def measure(
    samples_csv: Annotated[Path, typer.Argument(help="samples.csv manifest.")],
    out: Annotated[Path, typer.Option("--out", help="Output folder (views.csv, plants.csv).")],
    masks: Annotated[MaskSource, typer.Option("--masks", help="Label polygons (oracle) or the model.")] = MaskSource(DEFAULT_MASKS),
    weights: Annotated[Path | None, typer.Option("--weights", help="Model weights. Default: the shipped ones.")] = None,
    fuse: Annotated[Fuse, typer.Option(
        "--fuse", help="front (front-view diameter, side as fallback; most accurate), mean (the paper's "
        "phenotyping rule) or max (harvester safety margin).")] = Fuse.front,
    config: Annotated[Path | None, typer.Option(
        "--config", help="Measurement settings: a YAML or JSON file of MeasureConfig fields (the ones not "
        "given keep the defaults of the mask source). Default: those defaults.")] = None,
    conf: Conf = None,
    zoom: Zoom = None,
    flip_tta: FlipTta = None,
    mask_threshold: MaskThreshold = None,
    refiner: Refiner = None,
    edge_weights: EdgeWeights = None,
    edge_crop_scales: EdgeCropScales = None,
    edge_crop_fusion: EdgeCropFusion = None,
    edge_crop_flip: EdgeCropFlip = None,
    zoom_margin_variants: ZoomMarginVariants = None,
    edge_with_main: EdgeWithMain = None,
    backend: Backend = None,
    target: Target = None,
    centre_look: CentreLook = None,
    centre_look_deg: CentreLookDeg = None,
    join_same_head: JoinSameHead = None,
    rechoose_ambiguous: RechooseAmbiguous = None,
    rechoose_ambiguous_side: RechooseAmbiguousSide = None,
    resolve_indistinct: ResolveIndistinct = None,
    device: Device = "cpu",
    workers: Annotated[int, typer.Option("--workers", min=1, help="Parallel worker processes (Dask). Default: 1, "
                                         "one process running the pipelined chain.")] = 1,
    threads: Annotated[int | None, typer.Option(
        "--threads", min=0, help="With --workers 1: threads that read and segment the next captures while "
        "the current one is measured; 0: one capture after the other. Default: the cores available, at "
        "most 2.")] = None,
    scheduler: Annotated[str | None, typer.Option("--scheduler", help="Dask scheduler address.")] = None,
    resume: Annotated[bool, typer.Option("--resume", help="Skip captures already measured in OUT.")] = False,
    save_clouds: Annotated[bool, typer.Option(
        "--save-clouds", help="Also write OUT/clouds/<row>.ply (+ _disc_surface, _disc_edge): each capture's "
        "coloured cloud, mm, camera frame, for Open3D, CloudCompare or MeshLab.")] = False,
    report: Annotated[bool, typer.Option("--report/--no-report", help="Write OUT/report.html (the run, the "
                                         "plants, the captures to look at first).")] = True,
    quiet: Quiet = False,
) -> None:
    """Measure disc diameter and rim thickness per capture and per plant."""
    from sunkit.batch import run_measure

    seg = {"conf": conf, "zoom": zoom, "flip_tta": flip_tta, "mask_threshold": mask_threshold,
           "refiner": refiner, "edge_weights": edge_weights, "backend": backend, "target": target,
           "centre_look": centre_look, "centre_look_deg": centre_look_deg, "join_same_head": join_same_head,
           "rechoose_ambiguous": rechoose_ambiguous, "rechoose_ambiguous_side": rechoose_ambiguous_side,
           "resolve_indistinct": resolve_indistinct,
           "edge_crop_scales": edge_crop_scales,
           "edge_crop_fusion": edge_crop_fusion, "edge_crop_flip": edge_crop_flip,
           "zoom_margin_variants": zoom_margin_variants, "edge_with_main": edge_with_main}
    given = [f"--{k.replace('_', '-')}" for k, v in seg.items() if v is not None]
    if masks.value != "model" and (given or weights is not None):
        raise typer.BadParameter(f"{', '.join(given or ['--weights'])}: segmentation options need --masks model")
    views, plants = run_measure(
        samples_csv, out, masks=masks.value, weights=weights, fuse=fuse.value, workers=workers,
        scheduler=scheduler, resume=resume, progress=not quiet,
        config=_measure_config(config, masks.value),
        predict=predict_config(**seg) if masks.value == "model" else None, device=device, threads=threads,
        save_clouds=save_clouds,
    )
    if report and len(plants):
        from sunkit.run_report import write_run_report

        write_run_report(out)
    failed = int((views["status"] != "ok").sum()) if len(views) else 0
    withheld = 0
    if len(views) and "thickness_mm" in views and "view" in views:  # side views measured without a thickness
        side_ok = (views["view"] == "side") & (views["status"] == "ok")
        withheld = int((side_ok & views["thickness_mm"].isna()).sum())
    extra = f", {withheld} side views without a thickness (withheld: see flags)" if withheld else ""
    typer.echo(f"measured {len(views)} captures ({failed} failed{extra}), {len(plants)} plants -> {out}")
    if failed == len(views):  # nothing succeeded: the tables are written, the exit status says so
        typer.echo(f"sunkit: error: no capture of {samples_csv} could be measured (see {out}/views.csv)", err=True)
        raise typer.Exit(1)


def _measure_config(path: Path | None, masks: str):
    """The MeasureConfig of ``--config`` over the defaults of the mask source (None: those defaults),
    with one-line errors naming the file."""
    if path is None:
        return None
    import yaml

    from sunkit.errors import DataFileError
    from sunkit.measure.config import load_config

    if not path.is_file():
        raise DataFileError(f"{path}: measurement config file not found")
    try:
        return load_config(path, masks=masks)
    except yaml.YAMLError as exc:
        raise DataFileError(f"{path}: not a YAML or JSON file ({str(exc).splitlines()[0]})") from None


@app.command()
@guarded
def evaluate(
    plants_csv: Annotated[Path, typer.Argument(help="plants.csv written by `sunkit measure`.")],
    measurements_csv: Annotated[Path, typer.Argument(help="Reference measurements.csv.")],
    out: Annotated[Path, typer.Option("--out", help="Output folder (metrics.csv, report.html).")],
    intervals: Annotated[str | None, typer.Option(
        "--intervals", help="Size intervals, mm: 'diameter=170,220;thickness=28,40' (edges per trait; "
        "'trait=' for none). Default: diameter 170, 220; thickness 28, 40.")] = None,
    truth: Annotated[Path | None, typer.Option(
        "--truth", help="Exact values (truth.csv of synthetic data) to compare with as well.")] = None,
) -> None:
    """Agreement of measured and reference values: overall and per size interval."""
    from sunkit.evaluation import evaluate_run, format_summary
    from sunkit.stats.intervals import parse_intervals

    metrics = evaluate_run(plants_csv, measurements_csv, out, truth_csv=truth,
                           intervals=parse_intervals(intervals) if intervals is not None else None)
    for line in format_summary(metrics):
        typer.echo(line)
    typer.echo(f"wrote {Path(out) / 'metrics.csv'} and {Path(out) / 'report.html'}")
