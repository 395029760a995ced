"""``sunkit import coco|realsense|intrinsics``: your own captures and annotations in.

Each command is a thin wrapper: :func:`sunkit.io.coco.import_coco`,
:func:`sunkit.io.realsense.import_realsense` and :func:`sunkit.io.read_intrinsics`. What an import
leaves out (an image no manifest row has, a category that maps to no class) is printed, one line
each, before the summary line.
"""

from __future__ import annotations

from enum import StrEnum
from pathlib import Path
from typing import Annotated

import typer

from sunkit.cli.app import app, guarded

import_app = typer.Typer(help="Bring your own captures and annotations in: COCO, RealSense recordings, "
                         "RealSense intrinsics.", no_args_is_help=True)
app.add_typer(import_app, name="import")


class View(StrEnum):
    front = "front"
    side = "side"


@import_app.command("coco")
@guarded
def import_coco_command(
    annotations: Annotated[Path, typer.Argument(help="COCO instance-segmentation JSON (polygons or RLE).")],
    samples: Annotated[Path, typer.Option("--samples", help="samples.csv whose colour images were annotated.")],
    out: Annotated[Path, typer.Option("--out", help="Output folder: one YOLO-seg file per image and samples.csv.")],
    classes: Annotated[str, typer.Option(
        "--classes", help="COCO category of each sunkit class, e.g. disc_surface=disc,disc_edge=rim "
        "(a class left out keeps its own name).")] = "disc_surface=disc_surface,disc_edge=disc_edge",
) -> None:
    """COCO annotations -> YOLO-seg label files and a samples.csv pointing at them."""
    from sunkit.io.coco import import_coco, parse_classes

    result = import_coco(annotations, samples, out, classes=parse_classes(classes))
    for line in result.unmatched_images:
        typer.echo(f"unmatched image {line}")
    for line in result.unlabelled_rows:
        typer.echo(line)
    for line in (*result.skipped_categories, *result.notes):
        typer.echo(f"note: {line}")
    typer.echo(f"imported {result.matched} label file(s); {len(result.unmatched_images)} image(s) unmatched, "
               f"{len(result.unlabelled_rows)} row(s) unlabelled, {len(result.skipped_categories)} category "
               f"note(s) -> {result.samples_csv}")


@import_app.command("realsense")
@guarded
def import_realsense_command(
    recording: Annotated[Path, typer.Argument(help="RealSense recording: .bag (ROS1) or .db3 (ROS2).")],
    out: Annotated[Path, typer.Option("--out", help="Output folder; its samples.csv gains one row per frame.")],
    plant_id: Annotated[str, typer.Option("--plant-id", help="The plant the recording shows.")],
    view: Annotated[View, typer.Option("--view", help="front or side.")],
    frames: Annotated[int, typer.Option("--frames", min=1, help="Frames to take, spread evenly.")] = 5,
    split: Annotated[str, typer.Option("--split", help="split cell of the new rows: train, val, test or blank.")] = "",
) -> None:
    """RealSense recording -> aligned colour / depth PNGs, intrinsics JSON and samples.csv rows."""
    from sunkit.io.realsense import import_realsense

    r = import_realsense(recording, out, plant_id=plant_id, view=view.value, frames=frames, split=split)
    if len(r.frames) < frames:
        typer.echo(f"note: {recording} has only {r.available} frame(s) with colour and depth; took all")
    if r.undistorted:
        typer.echo(f"note: the colour stream of {recording} was undistorted (its intrinsics now have no distortion)")
    typer.echo(f"wrote {len(r.frames)} capture(s) of plant {plant_id} ({view.value}), frame(s) "
               f"{', '.join(map(str, r.frames))}; replaced {r.replaced} earlier row(s) -> {r.samples_csv}")


@import_app.command("intrinsics")
@guarded
def import_intrinsics_command(
    intrinsics: Annotated[Path, typer.Argument(help="Intrinsics JSON, the contract's or RealSense's "
                                               "(width, height, ppx, ppy, fx, fy, model, coeffs).")],
    out: Annotated[Path, typer.Option("--out", help="The contract's intrinsics JSON to write.")],
    depth_scale: Annotated[float | None, typer.Option(
        "--depth-scale",
        help="Metres per depth unit, for a file without depth_scale (0.001 for most RealSense D4xx).")] = None,
) -> None:
    """Check an intrinsics JSON (RealSense spellings too) and write it in the contract's form."""
    from sunkit.io import read_intrinsics, write_intrinsics

    intr = read_intrinsics(intrinsics, depth_scale=depth_scale)
    out.parent.mkdir(parents=True, exist_ok=True)
    write_intrinsics(out, intr)
    typer.echo(f"wrote {out} ({intr.width}x{intr.height} px, fx {intr.fx:g}, depth_scale {intr.depth_scale:g} m)")
