"""The ``sunkit`` command (stable interface: ``shared/DATA_CONTRACT.md``).

Each command is a thin wrapper around a library function; errors of the :class:`SunkitError` family
become one line on stderr and exit status 2, never a traceback.
"""

from __future__ import annotations

import functools
import json
import logging
import sys
from enum import StrEnum
from pathlib import Path
from typing import Annotated

import typer

from sunkit.errors import SunkitError

app = typer.Typer(
    name="sunkit",
    help="Non-contact phenotyping of sunflower heads from RGB-D captures.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
dataset_app = typer.Typer(help="Dataset cards: build and verify datasets.", no_args_is_help=True)
app.add_typer(dataset_app, name="dataset")

log = logging.getLogger("sunkit")


class MaskSource(StrEnum):
    labels = "labels"
    model = "model"


class Fuse(StrEnum):
    front = "front"
    mean = "mean"
    max = "max"


def _fail(message: str, code: int = 2) -> None:
    typer.echo(f"sunkit: error: {message}", err=True)
    raise typer.Exit(code)


def guarded(fn):
    """Turn sunkit errors into one stderr line and exit status 2."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except SunkitError as e:
            _fail(str(e))
        except KeyboardInterrupt:
            _fail("interrupted", code=130)

    return wrapper


Quiet = Annotated[bool, typer.Option("--quiet", "-q", help="No progress bars.")]


@app.callback()
def _main(verbose: Annotated[bool, typer.Option("--verbose", "-v", help="Debug logging.")] = False) -> None:
    logging.basicConfig(level=logging.DEBUG if verbose else logging.WARNING, format="%(levelname)s %(name)s: %(message)s")


@app.command()
@guarded
def synth(
    out_dir: Annotated[Path, typer.Argument(help="Output folder.")],
    plants: Annotated[int, typer.Option("--plants", min=1, help="Number of plants (front + side view each).")] = 4,
    seed: Annotated[int, typer.Option("--seed", help="Random seed; the same seed gives the same bytes.")] = 0,
    camera: Annotated[str, typer.Option("--camera", help="d435, d455, hd or mixed.")] = "mixed",
    profile: Annotated[str, typer.Option("--profile", help="Parameter ranges profile.")] = "default",
    workers: Annotated[
        int, typer.Option("--workers", min=1, help="Worker processes (the bytes do not depend on it).")
    ] = 1,
    quiet: Quiet = False,
) -> None:
    """Generate synthetic RGB-D sunflower scenes with exact ground truth."""
    from sunkit.synth import generate_dataset

    out = generate_dataset(out_dir, n_plants=plants, seed=seed, camera=camera, profile=profile, progress=not quiet,
                           workers=workers)
    typer.echo(f"wrote {out}")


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


@app.command()
@guarded
def measure(
    samples_csv: Annotated[Path, typer.Argument(help="samples.csv manifest.")],
    out: Annotated[Path, typer.Option("--out", help="Output folder (views.csv, plants.csv).")],
    masks: Annotated[MaskSource, typer.Option("--masks", help="Label polygons (oracle) or the model.")] = MaskSource.model,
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


@app.command()
@guarded
def evaluate(
    plants_csv: Annotated[Path, typer.Argument(help="plants.csv written by `sunkit measure`.")],
    measurements_csv: Annotated[Path, typer.Argument(help="Reference measurements.csv.")],
    out: Annotated[Path, typer.Option("--out", help="Output folder (metrics.csv, report.html).")],
) -> None:
    """Agreement of measured and reference values: overall and per size interval."""
    from sunkit.stats import evaluate_run

    metrics = evaluate_run(plants_csv, measurements_csv, out)
    overall = metrics[metrics["interval"] == "overall"]
    for r in overall.itertuples():
        typer.echo(f"{r.trait:9s} n={r.n:3d}  R2={r.r2:.4f}  MAE={r.mae:.2f} mm  RMSE={r.rmse:.2f} mm  MAPE={r.mape:.2f} %")
    typer.echo(f"wrote {Path(out) / 'metrics.csv'} and {Path(out) / 'report.html'}")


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


@dataset_app.command("build")
@guarded
def dataset_build(
    card: Annotated[str, typer.Argument(help="Card name (demo, train, benchmark) or YAML path.")],
    out: Annotated[Path, typer.Option("--out", help="Output folder.")],
    quiet: Quiet = False,
) -> None:
    """Regenerate a card's dataset and verify its checksum."""
    from sunkit.datasets import build_dataset, load_card

    c = load_card(card)
    build_dataset(c, out, progress=not quiet)
    typer.echo(f"built {c.name} in {out}; verified against {c.source}")


@dataset_app.command("verify")
@guarded
def dataset_verify(
    folder: Annotated[Path, typer.Argument(help="Dataset folder.")],
    card: Annotated[str, typer.Option("--card", help="Card name or YAML path.")],
) -> None:
    """Check a dataset folder against its card (file count, samples.csv sha256)."""
    from sunkit.datasets import load_card, verify_dataset

    c = load_card(card)
    found = verify_dataset(folder, c)
    typer.echo(f"{folder}: matches {c.name} ({found['files']} files, samples.csv {found['samples_sha256'][:12]}...)")


@app.command()
@guarded
def demo(
    out: Annotated[Path, typer.Option("--out", help="Output folder.")] = Path("runs/demo"),
    data: Annotated[Path, typer.Option("--data", help="Where the demo dataset lives.")] = Path("data/demo"),
    quiet: Quiet = False,
) -> None:
    """The main job end to end on the demo card: data, segmentation, measurement, evaluation."""
    from sunkit.demo import run_demo

    summary = run_demo(out, data_dir=data, progress=not quiet)
    typer.echo(summary)


def main() -> None:
    """Console-script entry point."""
    app(prog_name="sunkit")


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
