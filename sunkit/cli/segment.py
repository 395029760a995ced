"""``sunkit segment`` and ``sunkit model-info``: the segmentation model."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import pandas as pd
import typer

from sunkit.cli.app import Quiet, app, guarded
from sunkit.cli.seg_options import (
    Backend,
    Conf,
    Device,
    EdgeCropScales,
    EdgeWeights,
    FlipTta,
    MaskThreshold,
    Refiner,
    Zoom,
    predict_config,
)


@app.command()
@guarded
def segment(
    samples_csv: Annotated[Path, typer.Argument(help="samples.csv manifest.")],
    out: Annotated[Path, typer.Option("--out", help="Output folder for YOLO-seg predictions.")],
    weights: Annotated[Path | None, typer.Option("--weights", help="Model weights. Default: the shipped ones.")] = None,
    conf: Conf = None,
    zoom: Zoom = None,
    flip_tta: FlipTta = None,
    mask_threshold: MaskThreshold = None,
    refiner: Refiner = None,
    edge_weights: EdgeWeights = None,
    edge_crop_scales: EdgeCropScales = None,
    backend: Backend = None,
    device: Device = "cpu",
    resume: Annotated[bool, typer.Option("--resume", help="Skip captures already segmented in OUT (same inputs, "
                                         "weights and settings).")] = False,
    save_overlays: Annotated[bool, typer.Option("--save-overlays", help="Also write OUT/overlays/<name>.png per "
                                                "capture: the predicted mask outlines on the colour image (disc "
                                                "surface cyan, disc edge magenta).")] = False,
    quiet: Quiet = False,
) -> None:
    """Segment disc surface and disc edge with the MBLA-YOLO model."""
    from sunkit.batch.segment import segment_samples

    config = predict_config(conf=conf, zoom=zoom, flip_tta=flip_tta, mask_threshold=mask_threshold,
                            refiner=refiner, edge_weights=edge_weights, backend=backend,
                            edge_crop_scales=edge_crop_scales)
    path = segment_samples(samples_csv, out, config=config, weights=weights, device=device, resume=resume,
                           progress=not quiet, save_overlays=save_overlays)
    typer.echo(f"wrote {path}")
    errors = pd.read_csv(path, usecols=["segment_error"], keep_default_na=False)["segment_error"]
    if (errors != "").all():  # nothing succeeded
        typer.echo(f"sunkit: error: no capture of {samples_csv} could be segmented (see {path})", err=True)
        raise typer.Exit(1)


@app.command("model-info")
@guarded
def model_info(
    variant: Annotated[str, typer.Argument(help="yolo11n-seg, yolo11n-seg-ckmb, yolo11n-seg-ladh or mbla-yolo.")],
    classes: Annotated[int, typer.Option("--classes", min=1, help="Number of classes.")] = 2,
    imgsz: Annotated[int, typer.Option("--imgsz", min=32, help="Input size (px).")] = 640,
    as_json: Annotated[bool, typer.Option("--json", help="JSON with variant, params, params_fused, gflops, gflops_fused.")] = False,
) -> None:
    """Parameters and GFLOPs of a model variant (the paper's convention)."""
    from sunkit.seg import complexity

    info = complexity.model_info(variant, num_classes=classes, imgsz=imgsz)
    if as_json:
        typer.echo(json.dumps(info))
    else:
        typer.echo(complexity.format_model_info(info, complexity.model_info_true(variant, num_classes=classes, imgsz=imgsz)))
