"""``sunkit synth``, ``sunkit synth-crops``, ``sunkit dataset build|verify`` and ``sunkit demo``: data in."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from sunkit.cli.app import Quiet, app, dataset_app, guarded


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


@app.command("synth-crops")
@guarded
def synth_crops(
    out_dir: Annotated[Path, typer.Argument(help="Output folder (resumable: existing crops are kept).")],
    crops: Annotated[int, typer.Option("--crops", min=1, help="Number of side-view crops.")] = 1000,
    seed: Annotated[int, typer.Option("--seed", help="Seed of the plants (plant i as in `sunkit synth`).")] = 5000,
    camera: Annotated[str, typer.Option("--camera", help="d435, d455, hd or mixed.")] = "mixed",
    profile: Annotated[str, typer.Option("--profile", help="Parameter ranges profile.")] = "default",
    thick_keep: Annotated[float, typer.Option(
        "--thick-keep", min=0.0, max=1.0,
        help="Keep a plant whose rim is at least 28 mm thick with this probability (thin rims over-represented).",
    )] = 0.6,
    workers: Annotated[
        int, typer.Option("--workers", min=1, help="Worker processes (the bytes do not depend on it).")
    ] = 1,
    quiet: Quiet = False,
) -> None:
    """Render side-view zoom crops (one per plant) to train the disc-edge model."""
    from sunkit.synth.crops import CropSpec, write_crop_set

    out = write_crop_set(out_dir, crops, CropSpec(seed=seed, camera=camera, profile=profile, thick_keep=thick_keep),
                         progress=not quiet, workers=workers)
    typer.echo(f"wrote {out}")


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
