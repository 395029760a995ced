"""``run_measure``: measure every capture of a manifest into ``views.csv``, ``plants.csv`` and provenance.

See :mod:`sunkit.batch` for the run's steps, resume, row failures and parallel runs.
"""

from __future__ import annotations

import contextlib
import logging
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

import sunkit
from sunkit.batch.capture import (
    DEFAULT_MASKS,
    MASK_SOURCES,
    MeasureTask,
    failed_record,
    finish_task,
    measure_task,
    prepare_task,
)
from sunkit.batch.executors import run_pipelined, run_tasks
from sunkit.batch.observations import OUTPUT_FILES, write_tables
from sunkit.batch.shards import (
    gather_records,
    hash_sources,
    plan_rows,
    prepare_out_dir,
    read_shards,
    record_results,
)
from sunkit.batch.tables import FUSE_MODES, build_tables
from sunkit.errors import DataFileError, ManifestError, ValidationError
from sunkit.io import read_samples
from sunkit.measure.config import MeasureConfig
from sunkit.provenance import collect, hash_files, now_utc, write_provenance
from sunkit.seg.predict_config import PredictConfig
from sunkit.seg.weights import DEFAULT_WEIGHTS  # a path only: sunkit.seg.weights loads torch when reading

__all__ = ["code_fingerprint", "run_measure"]

logger = logging.getLogger(__name__)

_PATH_COLUMNS = ("color", "depth", "intrinsics", "labels")
_OUTPUTS = OUTPUT_FILES  # views.csv, plants.csv, observations.csv
_CODE_PARTS = ("io", "cloud", "measure", "seg", "batch")


def code_fingerprint() -> str:
    """SHA-256 over the source of the modules that shape a view measurement.

    Returns
    -------
    str
        Hex digest over ``sunkit/io``, ``sunkit/cloud``, ``sunkit/measure``, ``sunkit/seg`` and
        ``sunkit/batch``, so a resumed run never mixes results of different code (an edited
        checkout, another version).
    """
    return hash_sources(Path(sunkit.__file__).resolve().parent, _CODE_PARTS)


def default_threads() -> int:
    """Threads of the in-process pipelined run: the cores this process may use, at most 2 (the
    reading-and-segmenting stage; measuring runs in the calling thread beside them)."""
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        cores = os.cpu_count() or 1
    return max(1, min(2, cores))


def _check_options(masks: str, fuse: str, workers: int) -> None:
    if masks not in MASK_SOURCES:
        raise ValidationError(f"masks must be one of {', '.join(MASK_SOURCES)}, got {masks!r}")
    if fuse not in FUSE_MODES:
        raise ValidationError(f"fuse must be one of {', '.join(FUSE_MODES)}, got {fuse!r}")
    if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or workers < 1:
        raise ValidationError(f"workers must be a positive integer, got {workers!r}")


def _model_weights(weights: str | os.PathLike[str] | None) -> str:
    """Path of the model weights (default: the shipped weights); raises when the file is missing."""
    path = str(DEFAULT_WEIGHTS if weights is None else weights)
    if not Path(path).is_file():
        raise DataFileError(f"{path}: model weights not found")
    return path


@contextlib.contextmanager
def _pipeline_limits(threads: int, masks: str):
    """For a pipelined run (``threads > 0``): one BLAS thread and, with the model, one torch intra-op
    thread (what ONNX Runtime sessions loaded now take too) for the run, restored after; the same
    numbers as a serial run's, and the stages' threads do not oversubscribe the cores."""
    if not threads:
        yield
        return
    from threadpoolctl import threadpool_limits

    with contextlib.ExitStack() as stack:
        if masks == "model":
            from sunkit.seg.predict import intra_op_threads  # the model's side is loaded for this run anyway

            stack.enter_context(intra_op_threads(1))
        stack.enter_context(threadpool_limits(limits=1, user_api="blas"))
        yield


def _lost_record(task: MeasureTask, error: str) -> dict[str, Any]:
    return failed_record(task.plant_id, task.view, error)


def run_measure(
    samples_csv: str | os.PathLike[str],
    out_dir: str | os.PathLike[str],
    *,
    masks: str = DEFAULT_MASKS,
    weights: str | os.PathLike[str] | None = None,
    fuse: str = "front",
    workers: int = 1,
    scheduler: str | None = None,
    resume: bool = False,
    progress: bool = True,
    config: MeasureConfig | None = None,
    polygons: bool = False,
    command: Sequence[str] | str | None = None,
    predict: PredictConfig | None = None,
    device: str = "cpu",
    threads: int | None = None,
    save_clouds: bool = False,
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Measure every capture of a manifest; write ``views.csv``, ``plants.csv`` and ``provenance.json``.

    Parameters
    ----------
    samples_csv : str or PathLike
        ``samples.csv`` manifest (``data_manifests/CONTRACT.md``).
    out_dir : str or PathLike
        Output folder (created when missing).
    masks : {"model", "labels"}, keyword-only
        Masks from the segmentation model (default, :data:`sunkit.batch.DEFAULT_MASKS`, as for
        ``sunkit measure``) or from the label polygons (oracle segmentation).
    weights : str or PathLike, keyword-only
        Model weights for ``masks="model"`` (default: the shipped weights).
    fuse : {"front", "mean", "max"}, keyword-only
        Fusion of the front and side diameters: ``front`` (default: the front view's diameter, the
        side view's as a fallback; see :func:`sunkit.measure.fuse_plant`), ``mean`` (the paper's
        phenotyping rule) or ``max`` (a harvester's safety margin).
    workers : int, keyword-only
        1: measure in this process; more: a local Dask cluster of that many spawn-started processes.
    scheduler : str, keyword-only
        Address of an existing Dask scheduler (``tcp://host:8786``); overrides ``workers``.
    resume : bool, keyword-only
        Reuse the results of an earlier (possibly killed) run in ``out_dir`` whose inputs and
        parameters are unchanged; the tables are byte-identical to an uninterrupted run's.
    progress : bool, keyword-only
        Show a tqdm progress bar.
    config : MeasureConfig, keyword-only
        Measurement configuration passed to :func:`sunkit.measure.measure_view` (default: the
        defaults of the mask source, ``MeasureConfig.for_masks(masks)``); recorded in the provenance
        and in each capture's fingerprint.
    polygons : bool, keyword-only
        With ``masks="labels"``, pass the label polygons to ``measure_view`` as sub-pixel outlines
        (default False: masks only, the setting ``benchmarks/accuracy_measure.py`` reports by default).
    command : sequence of str or str, keyword-only
        Command line to record in the provenance (default ``sys.argv``).
    predict : PredictConfig, keyword-only
        Predictor settings for ``masks="model"`` (default: the deployed ones, ONNX Runtime backend);
        recorded in the provenance and in each capture's fingerprint.
    device : str, keyword-only
        Torch device of the model (``masks="model"``).
    threads : int, keyword-only
        The in-process run (``workers == 1``, no scheduler) is a pipeline
        (:func:`sunkit.batch.executors.run_pipelined`): ``threads`` threads read and segment the next
        captures while this thread measures, with the model's own intra-op threads set to 1. Default
        :func:`default_threads` (the cores available, at most 2); 0 runs one capture after the other
        in this thread. The tables are byte-identical either way.
    save_clouds : bool, keyword-only
        Also write each measured capture's clouds (scene, disc surface, disc edge; mm, camera frame)
        as ``out_dir/clouds/<row>.ply``, ``<row>_disc_surface.ply``, ``<row>_disc_edge.ply``.

    Returns
    -------
    views : pandas.DataFrame
        One row per manifest row, in manifest order: ``plant_id, view, diameter_mm, thickness_mm,
        n_points, status, error``, the measurement's extra columns, then the manifest's extra columns
        (``split`` and any other; renamed ``manifest_<name>`` if the name is taken). Lengths in mm.
    plants : pandas.DataFrame
        One row per plant in order of first appearance: ``plant_id, diameter_mm, thickness_mm,
        diameter_front_mm, diameter_side_mm``, the fusion's extra columns, ``n_views``, ``status``
        (``ok``, ``partial`` or ``failed``) and ``error``.

    Raises
    ------
    ManifestError
        The manifest is missing, unreadable or lacks a required column.
    ValidationError
        An option has an impossible value.
    DataFileError
        The model weights do not exist (``masks="model"``).
    """
    _check_options(masks, fuse, workers)
    threads = default_threads() if threads is None else threads
    if isinstance(threads, bool) or not isinstance(threads, (int, np.integer)) or threads < 0:
        raise ValidationError(f"threads must be an integer >= 0, got {threads!r}")
    started_at = now_utc()
    samples_csv = Path(samples_csv)
    try:
        manifest = read_samples(samples_csv, strict=False)  # row problems in row_error; manifest ones raise
    except DataFileError as exc:
        raise ManifestError(str(exc)) from None
    weights_path = _model_weights(weights) if masks == "model" else None
    cfg = config if config is not None else MeasureConfig.for_masks(masks)
    out = Path(out_dir)
    shard_dir = prepare_out_dir(out, resume=resume, outputs=_OUTPUTS)

    hashes = hash_files(p for c in _PATH_COLUMNS for p in manifest[c] if p)
    common = {  # what every capture's fingerprint shares
        "sunkit": sunkit.__version__,
        "code_sha256": code_fingerprint(),
        "masks": masks,
        "weights_sha256": hash_files([weights_path])[weights_path] if weights_path else None,
        "config": cfg.to_dict(),
        "polygons": bool(polygons) if masks == "labels" else False,
    }
    predict_cfg = predict or PredictConfig()
    if masks == "model":  # what the predictor does is part of each capture's result
        # the plant-level second opinion is not: a capture's shard is the same with it or without it
        common["predict"] = {k: v for k, v in predict_cfg.to_dict().items()
                             if k not in ("rechoose_ambiguous", "rechoose_ambiguous_side", "resolve_indistinct")}
        common["device"] = device
    provenance = {
        "input_hashes": {"manifest": hash_files([samples_csv]), "captures": hashes},
        "parameters": {
            "masks": masks,
            "weights": weights_path,
            "fuse": fuse,
            "workers": int(workers),
            "scheduler": scheduler,
            "resume": bool(resume),
            "polygons": common["polygons"],
            "code_sha256": common["code_sha256"],
            "measure_config": common["config"],
            "predict_config": predict_cfg.to_dict() if masks == "model" else None,
            "device": device if masks == "model" else None,
            "threads": int(threads) if workers == 1 and not scheduler else None,
        },
        "weights": weights_path,
        "command": command,
        "started_at": started_at,
    }
    write_provenance(out, **provenance)

    def make_task(row: Mapping[str, Any], fingerprint: str) -> MeasureTask:
        return MeasureTask(
            row=int(row["row"]), plant_id=str(row["plant_id"]), view=str(row["view"]),
            **{c: str(row[c]) for c in _PATH_COLUMNS}, masks=masks, weights=weights_path, config=cfg,
            polygons=bool(polygons), fingerprint=fingerprint, predict=predict if masks == "model" else None,
            device=device, clouds_dir=str(out / "clouds") if save_clouds else None,
        )

    existing = read_shards(out, geometry=False) if resume else {}  # the records only: memory stays small
    records, fingerprints, tasks = plan_rows(
        manifest, hashes, common, existing, path_columns=_PATH_COLUMNS, failed_record=failed_record,
        make_task=make_task,
    )
    reused = sum(fp is not None for fp in fingerprints) - len(tasks)
    if resume:
        logger.info("resume: %d of %d captures already measured", reused, len(manifest))

    pipelined = bool(threads and tasks and workers == 1 and not scheduler)
    with _pipeline_limits(threads if pipelined else 0, masks):
        if pipelined:
            results = run_pipelined(prepare_task, finish_task, tasks, threads=int(threads), ahead=2 * int(threads))
        else:
            results = run_tasks(measure_task, tasks, workers=int(workers), scheduler=scheduler,
                                failed_record=_lost_record, name="measure")
        transient = record_results(
            results, shard_dir, total=len(manifest), todo=len(tasks), progress=progress, desc="measure"
        )

    full = gather_records(out, manifest, records, fingerprints, transient, failed_record=failed_record)
    if masks == "model" and predict_cfg.target == "central":
        from sunkit.batch.rechoose import rechoose_ambiguous, resolve_indistinct

        if predict_cfg.resolve_indistinct:
            full = resolve_indistinct(out, manifest, full, fingerprints, make_task, fuse=fuse)
        if predict_cfg.rechoose_ambiguous:
            full = rechoose_ambiguous(out, manifest, full, fingerprints, make_task, fuse=fuse)
        if predict_cfg.rechoose_ambiguous_side:
            full = rechoose_ambiguous(out, manifest, full, fingerprints, make_task, fuse=fuse, view="side")
    views, plants = build_tables(full, manifest, fuse=fuse)
    write_tables(out, views, plants)  # views.csv, plants.csv, observations.csv
    provenance["extra"] = {
        "n_captures": len(views),
        "n_failed": int((views["status"] != "ok").sum()),
        "n_reused": reused,
        "n_plants": len(plants),
    }
    write_provenance(out, collect(**provenance, finished_at=now_utc()))
    return views, plants
