"""Steps that join several sunkit calls and reuse their output folder when it is still valid.

``ensure_measurement`` is the "measure this dataset" step of the notebooks: one call runs
:func:`sunkit.batch.run_measure` into a folder unless that folder already holds the same run, and
returns its tables. Get the dataset first with :func:`sunkit.datasets.ensure_dataset`.
"""

from __future__ import annotations

import dataclasses
import json
import os
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from sunkit.batch import code_fingerprint, run_measure
from sunkit.datasets import DatasetPaths, sha256_file
from sunkit.errors import DataFileError
from sunkit.measure import MeasureConfig
from sunkit.stats import read_plants

__all__ = ["MeasuredRun", "ensure_measurement"]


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
        Masks from the label polygons (oracle segmentation) or from the segmentation model.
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
              "measure_config": json.loads(json.dumps(dataclasses.asdict(MeasureConfig())))}
    if weights is not None:
        wanted["weights"] = str(weights)
    reused = _same_run(run_dir, samples_csv, wanted)
    if not reused:
        run_measure(samples_csv, run_dir, masks=masks, weights=weights, fuse=fuse, workers=workers,
                    resume=True, progress=progress)
    views = pd.read_csv(run_dir / "views.csv", dtype={"plant_id": str}, keep_default_na=True)
    return MeasuredRun(folder=run_dir, views=views, plants=read_plants(run_dir / "plants.csv"), reused=reused)
