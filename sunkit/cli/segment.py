"""``sunkit segment`` and ``sunkit model-info``: the segmentation model."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from sunkit.cli.app import Quiet, app, guarded


@app.command()
@guarded
def segment(
    samples_csv: Annotated[Path, typer.Argument(help="samples.csv manifest.")],
    out: Annotated[Path, typer.Option("--out", help="Output folder for YOLO-seg predictions.")],
    weights: Annotated[Path | None, typer.Option("--weights", help="Model weights (default: shipped).")] = None,
    conf: Annotated[float, typer.Option("--conf", min=0.0, max=1.0, help="Confidence threshold.")] = 0.25,
    zoom: Annotated[
        bool | None,
        typer.Option("--zoom/--no-zoom", help="Two-pass prediction: whole image, then a crop around the head "
                     "(default: as the weights were trained)."),
    ] = None,
    flip_tta: Annotated[
        bool | None,
        typer.Option("--flip-tta/--no-flip-tta", help="Also segment the mirrored image and fuse the two "
                     "(default: sunkit.seg.predict.DEFAULT_FLIP_TTA)."),
    ] = None,
    mask_threshold: Annotated[
        list[float] | None,
        typer.Option("--mask-threshold", help="Mask probability threshold; once for all classes, or twice "
                     "(disc_surface, disc_edge). Default: sunkit.seg.predict.DEFAULT_MASK_THRESHOLD."),
    ] = None,
    refiner: Annotated[
        str,
        typer.Option("--refiner", help="Second-stage disc-edge refiner: a file from `python -m "
                     "sunkit.seg.refine train`, 'none', or 'auto' (the shipped one, when it was trained on "
                     "these weights)."),
    ] = "auto",
    quiet: Quiet = False,
) -> None:
    """Segment disc surface and disc edge with the MBLA-YOLO model."""
    from sunkit.seg.predict import DEFAULT_FLIP_TTA, DEFAULT_MASK_THRESHOLD, segment_samples

    thr = tuple(mask_threshold) if mask_threshold else DEFAULT_MASK_THRESHOLD
    path = segment_samples(samples_csv, out, weights=weights, conf=conf, zoom=zoom, progress=not quiet,
                           flip_tta=DEFAULT_FLIP_TTA if flip_tta is None else flip_tta, mask_threshold=thr,
                           refiner=None if refiner.lower() == "none" else refiner)
    typer.echo(f"wrote {path}")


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
