"""Steps that join several sunkit calls and reuse their output folder when it is still valid.

``ensure_measurement`` is the "measure this dataset" step of the notebooks: one call runs
:func:`sunkit.batch.run_measure` into a folder unless that folder already holds the same run, and
returns its tables. Get the dataset first with :func:`sunkit.datasets.ensure_dataset` (or
:func:`sunkit.datasets.open_dataset` for a folder of your own captures). ``read_capture_masks``
reads one manifest row with the class masks the measurement uses, to look at them.
``write_demo_recordings`` records one synthetic plant as a front and a side RealSense recording, for
trying the path from recordings to ``plants.csv`` without a camera.
"""

from __future__ import annotations

import dataclasses
import json
import os
import re
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
import pandas as pd

from sunkit.batch import DEFAULT_MASKS, MASK_SOURCES, code_fingerprint, masks_from_labels, run_measure
from sunkit.datasets import DatasetPaths, sha256_file
from sunkit.errors import DataFileError, ValidationError
from sunkit.io import Capture, read_capture
from sunkit.measure import MeasureConfig
from sunkit.stats import read_plants

__all__ = ["DemoRecordings", "MeasuredRun", "ensure_measurement", "read_capture_masks", "write_demo_recordings"]


@dataclass(frozen=True)
class MeasuredRun:
    """The tables of a measurement run folder (columns: ``data_manifests/CONTRACT.md``).

    Attributes
    ----------
    folder : Path
        The run folder: ``views.csv``, ``plants.csv``, ``provenance.json``.
    views : pandas.DataFrame
        ``views.csv``: one row per capture (``plant_id, view, diameter_mm, thickness_mm, n_points,
        status, error``, ...), lengths in mm, ``plant_id`` as str.
    plants : pandas.DataFrame
        ``plants.csv`` as :func:`sunkit.stats.read_plants` reads it: one row per plant (``plant_id,
        diameter_mm, thickness_mm, diameter_front_mm, diameter_side_mm``, ..., ``n_views, status,
        error``), lengths in mm.
    reused : bool
        True when the folder already held this run, False when :func:`ensure_measurement` ran it.
    """

    folder: Path
    views: pd.DataFrame
    plants: pd.DataFrame
    reused: bool


def _samples_csv(dataset: DatasetPaths | str | os.PathLike[str]) -> Path:
    if isinstance(dataset, DatasetPaths):
        return dataset.samples
    path = Path(dataset)
    return path / "samples.csv" if path.is_dir() else path


def _same_run(run_dir: Path, samples_csv: Path, wanted: dict) -> bool:
    """Whether ``run_dir`` holds finished tables of this manifest, options and measuring code."""
    tables = [run_dir / n for n in ("views.csv", "plants.csv", "provenance.json")]
    if not all(p.is_file() for p in tables):
        return False
    try:
        record = json.loads(tables[2].read_text())
        manifest_hashes = set(record["inputs"]["manifest"].values())
        parameters = record["parameters"]
    except (json.JSONDecodeError, KeyError, TypeError, AttributeError):
        return False
    if manifest_hashes != {sha256_file(samples_csv)}:
        return False
    return all(parameters.get(k) == v for k, v in wanted.items())


def ensure_measurement(
    dataset: DatasetPaths | str | os.PathLike[str],
    run_dir: str | os.PathLike[str],
    *,
    masks: str = "labels",
    weights: str | os.PathLike[str] | None = None,
    fuse: str = "front",
    workers: int = 1,
    progress: bool = False,
) -> MeasuredRun:
    """Measure every capture of a dataset into ``run_dir`` unless it already holds that run.

    The folder is reused when its ``provenance.json`` records the same ``samples.csv`` (by sha256),
    the same ``masks`` and ``fuse``, label masks without sub-pixel polygons, the default
    :class:`sunkit.measure.MeasureConfig`, the same measuring code
    (:func:`sunkit.batch.code_fingerprint`), and the same ``weights`` when they are given. Otherwise :func:`sunkit.batch.run_measure` runs with
    ``resume=True``: captures already measured with the same inputs and options are taken from
    ``run_dir/.shards``, the others are measured, and the tables are byte-identical to a fresh run's.

    Parameters
    ----------
    dataset : DatasetPaths, str or PathLike
        What :func:`sunkit.datasets.ensure_dataset` returned, a dataset folder, or its ``samples.csv``.
    run_dir : str or PathLike
        Run folder (created when missing).
    masks : {"labels", "model"}, keyword-only
        Masks from the label polygons (oracle segmentation; every capture needs its label file) or
        from the segmentation model (what ``sunkit measure`` does by default).
    weights : str or PathLike, keyword-only
        Model weights for ``masks="model"`` (default: the shipped weights).
    fuse : {"front", "mean", "max"}, keyword-only
        Fusion of the front and side diameters (see :func:`sunkit.batch.run_measure`).
    workers : int, keyword-only
        1: measure in this process; more: a local Dask cluster of that many processes.
    progress : bool, keyword-only
        Show a progress bar while measuring.

    Returns
    -------
    MeasuredRun
        The folder, its ``views.csv`` and ``plants.csv`` read back from disk (the same tables whether
        the run was reused or made now), and whether it was reused.

    Raises
    ------
    ManifestError
        ``samples.csv`` is missing or unreadable.
    ValidationError
        An option has an impossible value.
    DataFileError
        The model weights do not exist (``masks="model"``).
    """
    samples_csv = _samples_csv(dataset)
    if not samples_csv.is_file():
        raise DataFileError(f"{samples_csv}: not found; get the dataset first (sunkit.datasets.ensure_dataset)")
    run_dir = Path(run_dir)
    wanted = {"masks": masks, "fuse": fuse, "polygons": False, "code_sha256": code_fingerprint(),
              "measure_config": json.loads(json.dumps(dataclasses.asdict(MeasureConfig.for_masks(masks))))}
    if weights is not None:
        wanted["weights"] = str(weights)
    reused = _same_run(run_dir, samples_csv, wanted)
    if not reused:
        run_measure(samples_csv, run_dir, masks=masks, weights=weights, fuse=fuse, workers=workers,
                    resume=True, progress=progress)
    views = pd.read_csv(run_dir / "views.csv", dtype={"plant_id": str}, keep_default_na=True)
    return MeasuredRun(folder=run_dir, views=views, plants=read_plants(run_dir / "plants.csv"), reused=reused)


@lru_cache(maxsize=2)
def _predictor(weights: str | None):
    from sunkit.seg.predict import load_predictor  # torch: only for model masks

    return load_predictor(weights)


def read_capture_masks(
    row: pd.Series, *, masks: str = DEFAULT_MASKS, weights: str | os.PathLike[str] | None = None
) -> tuple[Capture, np.ndarray]:
    """One manifest row's capture and the class masks the measurement uses, to look at them.

    Parameters
    ----------
    row : pandas.Series
        A row of :func:`sunkit.io.read_samples` (absolute ``color``, ``depth``, ``intrinsics``,
        ``labels`` paths).
    masks : {"model", "labels"}, keyword-only
        The segmentation model's masks (the deployed predictor, as ``sunkit measure --masks model``;
        loaded once and kept) or the row's label polygons rasterised.
    weights : str or PathLike, keyword-only
        Model weights for ``masks="model"`` (default: the shipped weights).

    Returns
    -------
    capture : Capture
        The colour (H, W, 3) uint8 and depth (H, W) uint16 images with their intrinsics.
    masks : ndarray, shape (2, H, W), bool
        Class 0 ``disc_surface``, class 1 ``disc_edge``.

    Raises
    ------
    ValidationError
        ``masks`` is neither ``model`` nor ``labels``, or ``masks="labels"`` for a row without a label
        file (the message names the row).
    DataFileError, CaptureError, IntrinsicsError, LabelError
        A file of the row is missing or breaks the data contract.
    """
    if masks not in MASK_SOURCES:
        raise ValidationError(f"masks must be one of {', '.join(MASK_SOURCES)}, got {masks!r}")
    capture = read_capture(row["color"], row["depth"], row["intrinsics"], view=row["view"])
    if masks == "model":
        predictor = _predictor(None if weights is None else str(weights))
        extra = {"depth_mm": capture.depth_mm()} if predictor.needs_depth else {}
        return capture, predictor.predict(capture.color, **extra).masks
    if not row.get("labels"):
        raise ValidationError(f"row {row.get('row', '?')} (plant {row['plant_id']}, {row['view']} view) has no "
                              "label file; masks='labels' needs one per capture, masks='model' does not")
    return capture, masks_from_labels(row["labels"], *capture.shape)


@dataclass(frozen=True)
class DemoRecordings:
    """What :func:`write_demo_recordings` wrote, and the synthetic plant's exact values.

    Attributes
    ----------
    front, side : Path
        The ``.db3`` recordings of the front and the side view.
    n_frames : int
        Frames in each recording.
    diameter_mm, thickness_mm : float
        The generator's exact disc diameter and rim thickness (mm), which real captures never have.
    """

    front: Path
    side: Path
    n_frames: int
    diameter_mm: float
    thickness_mm: float


def write_demo_recordings(
    folder: str | os.PathLike[str], *, plant_id: str = "017", seed: int = 7, n_frames: int = 6,
    camera: str = "d435", image_scale: float = 1.0,
) -> DemoRecordings:
    """Record one synthetic plant as a front and a side RealSense recording, as a camera held still would.

    Plant 0 of ``seed`` (:func:`sunkit.synth.synthesize_plant`) is rendered once per view; each of
    the ``n_frames`` frames of a view is that scene with its own depth-sensor noise
    (:func:`sunkit.synth.sensor.apply_depth_sensor`), and the frames are recorded with
    :func:`sunkit.io.realsense.write_recording`. The same arguments give the same pixels.

    Parameters
    ----------
    folder : str or PathLike
        Output folder (created): ``<plant_id>_front.db3`` and ``<plant_id>_side.db3``, replaced when
        they exist.
    plant_id : str, keyword-only
        Used in the file names only.
    seed : int, keyword-only
        The synthetic plant (as ``sunkit synth --seed``) and the frames' depth noise.
    n_frames : int, keyword-only
        Frames per recording (at least 2: a playback may drop the first).
    camera : str, keyword-only
        Camera model: ``d435`` (640x480), ``d455`` (848x480), ``hd`` (1280x720) or ``mixed``.
    image_scale : float, keyword-only
        Scale of the camera image (1.0: the sensor's resolution).

    Returns
    -------
    DemoRecordings
        The two paths and the plant's exact diameter and thickness (mm).

    Raises
    ------
    ValidationError
        ``n_frames`` below 2, or a camera or scale the generator refuses.
    SunkitError
        pyrealsense2 is not installed.
    """
    from sunkit.io.realsense import write_recording
    from sunkit.synth import synthesize_plant
    from sunkit.synth.sensor import apply_depth_sensor

    if int(n_frames) < 2:
        raise ValidationError(f"n_frames must be at least 2 (a playback may drop the first frame), got {n_frames}")
    plant = synthesize_plant(int(seed), 0, camera=camera, image_scale=float(image_scale))
    rng = np.random.default_rng([int(seed), 1])  # the frames' depth noise, apart from the scene's streams
    paths = {}
    for v in plant.views:
        frames = [Capture(v.render.color, apply_depth_sensor(v.render.z_mm, v.render.cos_incidence, rng, v.sensor),
                          v.intrinsics(), plant_id=plant_id, view=v.view) for _ in range(int(n_frames))]
        stem = re.sub(r"[^A-Za-z0-9._-]+", "_", str(plant_id)) or "plant"
        paths[v.view] = write_recording(Path(folder) / f"{stem}_{v.view}.db3", frames)
    head = plant.plant.head
    return DemoRecordings(front=paths["front"], side=paths["side"], n_frames=int(n_frames),
                          diameter_mm=float(head.diameter_mm), thickness_mm=float(head.thickness_mm))
