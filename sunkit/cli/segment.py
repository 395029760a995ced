"""``sunkit segment`` and ``sunkit model-info``: the segmentation model."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import pandas as pd
import typer

from sunkit.cli.app import Quiet, app, guarded
from sunkit.seg.predict_config import PredictConfig


@app.command()
@guarded
def segment(
    samples_csv: Annotated[Path, typer.Argument(help="samples.csv manifest.")],
    out: Annotated[Path, typer.Option("--out", help="Output folder for YOLO-seg predictions.")],
    weights: Annotated[Path | None, typer.Option("--weights", help="Model weights (default: shipped).")] = None,
    conf: Annotated[
        float | None,
        typer.Option("--conf", min=0.0, max=1.0, help="Confidence threshold (default: PredictConfig.conf)."),
    ] = None,
    zoom: Annotated[
        bool | None,
        typer.Option("--zoom/--no-zoom", help="Two-pass prediction: whole image, then a crop around the head "
                     "(default: as the weights were trained)."),
    ] = None,
    flip_tta: Annotated[
        bool | None,
        typer.Option("--flip-tta/--no-flip-tta", help="Also segment the mirrored image and fuse the two "
                     "(default: sunkit.seg.predict.PredictConfig.flip_tta)."),
    ] = None,
    mask_threshold: Annotated[
        list[float] | None,
        typer.Option("--mask-threshold", help="Mask probability threshold; once for all classes, or twice "
                     "(disc_surface, disc_edge). Default: sunkit.seg.predict.PredictConfig.mask_threshold."),
    ] = None,
    refiner: Annotated[
        str | None,
        typer.Option("--refiner", help="Second-stage disc-edge refiner: a file from `sunkit refine train`, "
                     "'none', or 'auto' (default: the shipped one, when it was trained on these weights)."),
    ] = None,
    edge_weights: Annotated[
        str | None,
        typer.Option("--edge-weights", help="Single-task disc-edge model for the zoom crop of side views: a file "
                     "from `sunkit train` with classes [1], 'none', or 'auto' (default: the shipped one when "
                     "it exists)."),
    ] = None,
    resume: Annotated[bool, typer.Option("--resume", help="Skip captures already segmented in OUT (same inputs, "
                                         "weights and settings).")] = False,
    quiet: Quiet = False,
) -> None:
    """Segment disc surface and disc edge with the MBLA-YOLO model."""
    from sunkit.batch.segment import segment_samples

    options = {"conf": conf, "zoom": zoom, "flip_tta": flip_tta,
               "mask_threshold": tuple(mask_threshold) if mask_threshold else None, "refiner": refiner,
               "edge_weights": edge_weights}
    config = PredictConfig(**{k: v for k, v in options.items() if v is not None})
    if refiner is not None and refiner.lower() == "none":
        config = config.replace(refiner=None)
    if edge_weights is not None and edge_weights.lower() == "none":
        config = config.replace(edge_weights=None)
    path = segment_samples(samples_csv, out, config=config, weights=weights, resume=resume, progress=not quiet)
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
