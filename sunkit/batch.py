"""The batch measurement runner behind ``sunkit measure``: robust, resumable, parallel.

A phenotyping campaign is thousands of captures; one unreadable file must not cost the rest and a
killed run must not start over. :func:`run_measure` therefore

1. reads the manifest (:func:`sunkit.io.read_samples` with ``strict=False``); a manifest that is
   unusable as a whole (missing, unreadable, a required column missing) raises
   :class:`~sunkit.errors.ManifestError`; a bad *row* only fails that row;
2. hashes every input file (SHA-256, streamed) and gives each capture a *fingerprint*: its plant,
   view, paths, file hashes, mask source, weights hash, measurement configuration, the sunkit
   version and a hash of the measuring code (:func:`code_fingerprint`);
3. measures each capture (serially, or on Dask workers) and records the result **as soon as it is
   known** in ``OUT/.shards/<fingerprint>.json``, written atomically (temporary file, ``fsync``,
   :func:`os.replace`), so a ``kill -9`` loses at most the captures in flight;
4. builds ``OUT/views.csv`` and ``OUT/plants.csv`` from the shards, in manifest order, with fixed
   float formatting (``%.10g``); the same inputs always give the same bytes, whether the run was
   serial, parallel, or resumed after a kill;
5. writes ``OUT/provenance.json`` (:mod:`sunkit.provenance`) at the start (``finished_at`` null) and
   again at the end.

With ``resume=True`` a capture whose shard exists *and* whose fingerprint still matches (same files,
same bytes, same parameters, same code) is not measured again; anything changed is measured afresh.
Without ``resume`` the shards of an earlier run are discarded first. Shards stay in ``OUT/.shards``
after a run (plain JSON, no pickle), so a later ``--resume`` over a grown manifest measures only the
new captures. Two runs must not write into one folder at the same time.

Row failures
------------
A row fails (``status`` ``failed``, the reason in ``error``) and the run goes on when the manifest
row is invalid (unknown view, blank plant_id or path, a duplicate ``(plant_id, view)``: the *later*
row fails), when a file is missing, unreadable or truncated, when the capture breaks the data contract
(colour/depth size mismatch, 8-bit depth, intrinsics missing a key or with a non-positive focal length),
when a label file is malformed (garbage or out-of-range coordinates) or empty, or when the depth image
is all zero; the error text then starts with the exception's class name (``CaptureError: ...``). When
the geometry cannot measure, :func:`sunkit.measure.measure_view` returns the row as failed with its
own reason. An exception of a type sunkit does not document (a bug) still fails only its row; its text
starts with ``unexpected <Type>`` and the traceback is logged at DEBUG and kept in the shard (key
``traceback``). A Dask worker that dies (a segfault in a native library) fails the captures it held
with ``worker failure (KilledWorker ...)``; these get no shard, so ``--resume`` measures them again.

Plants
------
``plants.csv`` has one row per plant in order of first appearance, fused from its views
(``sunkit.measure.fuse_plant``, which ignores failed views), plus ``n_views`` (views measured),
``status`` and ``error``: ``ok`` when both views were measured; ``partial`` when one view is missing
from the manifest or failed, in which case the plant still gets the traits its remaining view gives
(a front view alone: ``diameter_mm`` = ``diameter_front_mm``, ``thickness_mm`` and
``diameter_side_mm`` blank; a side view alone: ``thickness_mm``, ``diameter_side_mm`` and
``diameter_mm``) and ``error`` says which view is missing and why; ``failed`` when no view could be
measured (all traits blank).

Parallel runs
-------------
``workers > 1`` starts a Dask ``LocalCluster`` of ``workers`` processes with one thread each, started
with ``spawn`` (never ``fork``: a forked Open3D/OpenMP runtime can deadlock), and with
``OMP_NUM_THREADS=1`` so workers do not oversubscribe the cores. In every mode (serial included) BLAS
runs single-threaded while a capture is measured (``threadpoolctl``): a multi-threaded BLAS reduction
may round differently, and the tables must not depend on how the run was spread. ``scheduler="tcp://host:8786"``
connects to an existing Dask cluster instead; its workers must see the input paths and have sunkit
installed. Shards are written by the calling process as results arrive, so workers need no write
access to ``OUT``. Scripts that call :func:`run_measure` with workers must guard their top level with
``if __name__ == "__main__":`` (spawned processes re-import the main module).
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import json
import logging
import math
import os
import shutil
import traceback
from collections.abc import Iterable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from threadpoolctl import threadpool_limits
from tqdm import tqdm
from tqdm.contrib.logging import logging_redirect_tqdm

import sunkit
from sunkit.errors import DataFileError, ManifestError, MeasurementError, SunkitError, ValidationError
from sunkit.provenance import collect, hash_files, now_utc, write_provenance

__all__ = [
    "MASK_SOURCES",
    "FUSE_MODES",
    "PLANT_COLUMNS",
    "VIEW_COLUMNS",
    "code_fingerprint",
    "format_table",
    "masks_from_labels",
    "measure_capture",
    "read_shards",
    "run_measure",
]

logger = logging.getLogger(__name__)

MASK_SOURCES = ("labels", "model")
FUSE_MODES = ("front", "mean", "max")
VIEW_COLUMNS = ("plant_id", "view", "diameter_mm", "thickness_mm", "n_points", "status", "error")
"""The contract's first columns of ``views.csv``; extra measurement columns and the manifest's own
extra columns follow."""
PLANT_COLUMNS = ("plant_id", "diameter_mm", "thickness_mm", "diameter_front_mm", "diameter_side_mm")
"""The contract's first columns of ``plants.csv``; fusion extras, ``n_views``, ``status`` and
``error`` follow."""

SHARD_DIR = ".shards"
SHARD_SCHEMA = 1
_FLOAT_FORMAT = "%.10g"
_MANIFEST_INTERNAL = ("row", "plant_id", "view", "color", "depth", "intrinsics", "labels", "row_error")
_DOCUMENTED_ERRORS = (SunkitError, OSError, ValueError)
_PREDICTORS: dict[str, Any] = {}
_LOST_RETRIES = 2  # resubmissions of a task whose finished result was lost with its worker


# ----------------------------------------------------------------------------------------------
# One capture
# ----------------------------------------------------------------------------------------------
def masks_from_labels(labels_path: str | os.PathLike[str], height: int, width: int) -> np.ndarray:
    """Rasterise a YOLO-seg label file into the measurement's masks.

    Parameters
    ----------
    labels_path : str or PathLike
        Label file (contract format); all fragments of a class are merged.
    height, width : int
        Image size in pixels.

    Returns
    -------
    (2, H, W) bool
        Class 0 ``disc_surface``, class 1 ``disc_edge``.

    Raises
    ------
    DataFileError
        The file is missing or unreadable.
    LabelError
        A line is malformed (non-numeric or out-of-range coordinates, unknown class).
    MeasurementError
        The file holds no instance (an empty label file is valid, but there is nothing to measure).
    """
    return _read_label_masks(labels_path, height, width)[0]


def _read_label_masks(labels_path: str | os.PathLike[str], height: int, width: int) -> tuple[np.ndarray, list]:
    from sunkit.io import rasterize_labels, read_labels

    instances = read_labels(labels_path, num_classes=2)
    if not instances:
        raise MeasurementError(f"{labels_path}: label file is empty (no instance); nothing to measure")
    return rasterize_labels(instances, height, width, num_classes=2), instances


def _predictor(weights: str | None) -> Any:
    """The segmentation predictor for ``weights``, loaded once per process."""
    key = str(weights)
    if key not in _PREDICTORS:
        from sunkit.seg.predict import load_predictor  # torch only when the model is asked for

        _PREDICTORS[key] = load_predictor(weights)
    return _PREDICTORS[key]


def measure_capture(
    color: str | os.PathLike[str],
    depth: str | os.PathLike[str],
    intrinsics: str | os.PathLike[str],
    labels: str | os.PathLike[str] | None = None,
    *,
    plant_id: str,
    view: str,
    masks: str = "labels",
    weights: str | os.PathLike[str] | None = None,
    config: Any = None,
    polygons: bool = False,
) -> Any:
    """Measure one capture from its files (one manifest row), raising on unusable input.

    Parameters
    ----------
    color, depth, intrinsics : str or PathLike
        Capture files (contract formats).
    labels : str or PathLike, optional
        YOLO-seg label file; required when ``masks="labels"``.
    plant_id, view : str, keyword-only
        Identity of the capture (``view`` is ``front`` or ``side``).
    masks : {"labels", "model"}, keyword-only
        Masks from the label polygons or from the segmentation model.
    weights : str or PathLike, keyword-only
        Model weights for ``masks="model"`` (default: the shipped weights). The predictor is loaded
        once per process and reused.
    config : optional, keyword-only
        Passed to :func:`sunkit.measure.measure_view`.
    polygons : bool, keyword-only
        With ``masks="labels"``, also pass the label polygons to ``measure_view`` (sub-pixel region
        outlines instead of the rasterised masks' pixel cracks).

    Returns
    -------
    ViewMeasurement
        As returned by :func:`sunkit.measure.measure_view` (``status="failed"`` with a reason when
        the geometry cannot measure).

    Raises
    ------
    DataFileError, CaptureError, IntrinsicsError, LabelError
        Unreadable or contract-breaking input.
    MeasurementError
        Nothing to measure (empty labels, all-zero depth) or the geometry cannot measure.
    """
    from sunkit.io import read_capture
    from sunkit.measure import measure_view

    capture = read_capture(color, depth, intrinsics, plant_id=plant_id, view=view)
    if not capture.depth.any():
        raise MeasurementError(f"{depth}: depth image is all zero (no measurement anywhere)")
    height, width = capture.shape
    if masks == "labels":
        if not labels:
            raise ValidationError(
                f"row of plant {plant_id!r}, view {view!r}: labels column is blank; "
                "--masks labels needs a label file (or use --masks model)"
            )
        mask_stack, instances = _read_label_masks(labels, height, width)
        outlines = instances if polygons else None
    elif masks == "model":
        predicted = np.asarray(_predictor(None if weights is None else str(weights)).predict(capture.color).masks)
        if predicted.shape != (2, height, width):
            raise MeasurementError(
                f"{color}: model masks have shape {predicted.shape}, expected (2, {height}, {width})"
            )
        mask_stack = predicted.astype(bool)
        outlines = None
    else:
        raise ValidationError(f"masks must be one of {', '.join(MASK_SOURCES)}, got {masks!r}")
    return measure_view(capture, mask_stack, view=view, config=config, polygons=outlines)


@dataclasses.dataclass(frozen=True)
class _Task:
    """One capture to measure; picklable, so it travels to Dask workers."""

    row: int
    plant_id: str
    view: str
    color: str
    depth: str
    intrinsics: str
    labels: str
    masks: str
    weights: str | None
    config: Any
    polygons: bool
    fingerprint: str


def _failed_record(plant_id: str, view: str, error: str) -> dict[str, Any]:
    return {
        "plant_id": plant_id,
        "view": view,
        "diameter_mm": None,
        "thickness_mm": None,
        "n_points": 0,
        "status": "failed",
        "error": error,
    }


def _run_task(task: _Task) -> dict[str, Any]:
    """Measure one capture and return its shard payload; never raises for a bad capture."""
    measurement = None
    tb = None
    try:
        with threadpool_limits(limits=1, user_api="blas"):  # same numbers in every mode, no oversubscription
            measurement = measure_capture(
                task.color,
                task.depth,
                task.intrinsics,
                task.labels or None,
                plant_id=task.plant_id,
                view=task.view,
                masks=task.masks,
                weights=task.weights,
                config=task.config,
                polygons=task.polygons,
            )
    except _DOCUMENTED_ERRORS as exc:
        record = _failed_record(task.plant_id, task.view, f"{type(exc).__name__}: {exc}")
    except Exception as exc:  # noqa: BLE001 - a bug must fail its row only, named and logged
        tb = traceback.format_exc()
        logger.debug("row %d (%s, %s): unexpected error\n%s", task.row, task.plant_id, task.view, tb)
        record = _failed_record(task.plant_id, task.view, f"unexpected {type(exc).__name__}: {exc}")
    else:
        record = _jsonable(measurement.to_dict())
        record["plant_id"] = task.plant_id
        record["view"] = task.view
        record.setdefault("status", "ok")
        record.setdefault("error", None)
    return {
        "schema": SHARD_SCHEMA,
        "fingerprint": task.fingerprint,
        "row": task.row,
        "plant_id": task.plant_id,
        "view": task.view,
        "record": record,
        "traceback": tb,
    }


# ----------------------------------------------------------------------------------------------
# Shards
# ----------------------------------------------------------------------------------------------
def _jsonable(value: Any) -> Any:
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, np.ndarray):
        return [_jsonable(v) for v in value.tolist()]
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, os.PathLike):
        return os.fspath(value)
    return value


def _view_from_record(record: Mapping[str, Any]) -> Any:
    """Rebuild the ViewMeasurement of a views.csv record (for fusion), from JSON only (no pickle).

    Uses ``ViewMeasurement.from_dict`` when the class has one, else its dataclass fields (``to_dict``
    is ``asdict`` without ``params``, which fusion does not use).
    """
    from sunkit.measure import ViewMeasurement

    if hasattr(ViewMeasurement, "from_dict"):
        return ViewMeasurement.from_dict(dict(record))
    names = {f.name for f in dataclasses.fields(ViewMeasurement)}
    kwargs = {k: ("" if v is None and k in ("error", "flags") else v) for k, v in record.items() if k in names}
    for key in ("diameter_mm", "thickness_mm"):
        if kwargs.get(key) is None:
            kwargs[key] = float("nan")
    return ViewMeasurement(**kwargs)


def _write_atomic(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with open(tmp, "w", encoding="utf-8") as fh:
        fh.write(text)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


def _fsync_dir(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:  # not supported on this platform / file system
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _write_shard(shard_dir: Path, payload: Mapping[str, Any]) -> None:
    # insertion order kept (not sort_keys): the record's key order is the views.csv column order
    _write_atomic(shard_dir / f"{payload['fingerprint']}.json", json.dumps(payload) + "\n")


def read_shards(out_dir: str | os.PathLike[str]) -> dict[str, dict[str, Any]]:
    """Read the per-capture result shards of a run folder.

    Parameters
    ----------
    out_dir : str or PathLike
        A ``sunkit measure`` output folder.

    Returns
    -------
    dict of str to dict
        ``{fingerprint: payload}``; payload keys ``row``, ``plant_id``, ``view``, ``record`` (the
        views.csv row: ``ViewMeasurement.to_dict()`` or a failure), ``traceback`` (unexpected errors). Unreadable
        or partial shards are skipped with a warning (their captures are measured again on resume).
    """
    shard_dir = Path(out_dir) / SHARD_DIR
    shards: dict[str, dict[str, Any]] = {}
    if not shard_dir.is_dir():
        return shards
    for path in sorted(shard_dir.glob("*.json")):
        try:
            payload = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            logger.warning("%s: unreadable shard skipped (%s)", path, exc)
            continue
        if (
            not isinstance(payload, dict)
            or payload.get("schema") != SHARD_SCHEMA
            or payload.get("fingerprint") != path.stem
            or not isinstance(payload.get("record"), dict)
        ):
            logger.warning("%s: shard of another format skipped", path)
            continue
        shards[path.stem] = payload
    return shards


def _fingerprint(row: Mapping[str, Any], hashes: Mapping[str, str | None], common: Mapping[str, Any]) -> str:
    paths = {c: str(row[c]) for c in ("color", "depth", "intrinsics", "labels")}
    ident = {
        "schema": SHARD_SCHEMA,
        "plant_id": str(row["plant_id"]),
        "view": str(row["view"]),
        "paths": paths,
        "sha256": {c: hashes.get(p) for c, p in paths.items() if p},
        **common,
    }
    return hashlib.sha256(json.dumps(ident, sort_keys=True, default=repr).encode()).hexdigest()


# ----------------------------------------------------------------------------------------------
# Executors
# ----------------------------------------------------------------------------------------------
def _run_serial(tasks: Sequence[_Task]) -> Iterator[dict[str, Any]]:
    for task in tasks:
        yield _run_task(task)


def _run_dask(tasks: Sequence[_Task], *, workers: int, scheduler: str | None) -> Iterator[dict[str, Any]]:
    import dask
    from distributed import Client, LocalCluster, as_completed

    cluster = None
    with dask.config.set({"distributed.worker.multiprocessing-method": "spawn"}):
        if scheduler:
            try:
                client = Client(scheduler, timeout="20s")
            except (OSError, TimeoutError) as exc:
                raise ValidationError(f"cannot connect to the Dask scheduler {scheduler!r}: {exc}") from None
        else:
            threads_env = {k: "1" for k in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")}
            cluster = LocalCluster(
                n_workers=workers,
                threads_per_worker=1,
                processes=True,
                dashboard_address="127.0.0.1:0",  # a free port: no clash (and no warning) with a running cluster
                env=threads_env,
            )
            client = Client(cluster)
    try:
        by_key: dict[str, tuple[_Task, int]] = {}  # future key -> (task, attempt)

        def submit(task: _Task, attempt: int) -> Any:
            key = f"measure-{task.row}-{task.fingerprint[:12]}" + (f"-retry{attempt}" if attempt else "")
            fut = client.submit(_run_task, task, pure=False, key=key)
            by_key[fut.key] = (task, attempt)
            return fut

        pending = as_completed([submit(task, 0) for task in tasks])
        for fut in pending:
            task, attempt = by_key.pop(fut.key)
            if fut.status == "finished":
                yield fut.result()
            elif fut.status != "error" and attempt < _LOST_RETRIES:
                # a finished result held by a worker that died before we fetched it: compute it again
                logger.info("row %d: task %s, resubmitting", task.row, fut.status)
                pending.add(submit(task, attempt + 1))
            else:  # the task's worker died (KilledWorker) or it was lost again: report, keep no shard
                reason = f"task {fut.status}"
                if fut.status == "error":
                    exc = fut.exception()
                    reason = f"{type(exc).__name__}: {exc}"
                yield {
                    "transient": True,
                    "row": task.row,
                    "fingerprint": task.fingerprint,
                    "record": _failed_record(
                        task.plant_id, task.view, f"worker failure ({reason}); run again with --resume"
                    ),
                }
            fut.release()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


# ----------------------------------------------------------------------------------------------
# Tables
# ----------------------------------------------------------------------------------------------
def _format_cell(value: Any) -> str:
    if value is None or value is pd.NA:
        return ""
    if isinstance(value, (bool, np.bool_)):
        return "true" if value else "false"
    if isinstance(value, (float, np.floating)):
        return "" if math.isnan(value) else _FLOAT_FORMAT % (value + 0.0)  # + 0.0: no "-0"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (list, tuple)):
        return ";".join(_format_cell(v) for v in value)
    if isinstance(value, Mapping):
        return json.dumps(_jsonable(value), sort_keys=True)
    return str(value)


def format_table(df: pd.DataFrame) -> str:
    """CSV text of a table with deterministic formatting (what ``views.csv``/``plants.csv`` hold).

    Floats are written with ``%.10g`` and blank for NaN/None, integers as integers (also in a column
    that has blanks), booleans as ``true``/``false``, lists joined with ``;``; ``\\n`` line endings.
    """
    text = df.copy()
    for column in text.columns:
        text[column] = [_format_cell(v) for v in df[column].tolist()]
    return text.to_csv(index=False, lineterminator="\n")


def _ordered_columns(records: Sequence[Mapping[str, Any]], first: Sequence[str]) -> list[str]:
    """``first`` then the other keys: those of good rows in first-seen order, then those of failed rows.

    Keys of failed rows come last so that a failed row never changes the column order of good rows.
    """
    columns = list(first)
    seen = set(columns)
    for want_ok in (True, False):
        for rec in records:
            if (rec.get("status") == "ok") != want_ok:
                continue
            for key in rec:
                if key not in seen:
                    seen.add(key)
                    columns.append(key)
    return columns


def _views_table(records: Sequence[Mapping[str, Any]], manifest: pd.DataFrame) -> pd.DataFrame:
    columns = _ordered_columns(records, VIEW_COLUMNS)
    views = pd.DataFrame([{c: rec.get(c) for c in columns} for rec in records], columns=columns)
    for column in ("diameter_mm", "thickness_mm"):
        views[column] = pd.to_numeric(views[column], errors="coerce").astype(float)
    views["n_points"] = pd.array(
        [None if v is None or (isinstance(v, float) and math.isnan(v)) else int(v) for v in views["n_points"]],
        dtype="Int64",
    )
    for column in manifest.columns:
        if column in _MANIFEST_INTERNAL:
            continue
        name = column if column not in views.columns else f"manifest_{column}"
        views[name] = manifest[column].to_numpy()
    return views


def _plant_notes(
    plant_id: str, rows: Sequence[tuple[str, Mapping[str, Any]]]
) -> tuple[list[str], str, str]:
    """Views measured, status and error text of one plant from its (view, record) rows."""
    ok_views = [view for view, rec in rows if rec.get("status") == "ok"]
    problems = []
    for view in ("front", "side"):
        if view in ok_views:
            continue
        failed = [rec for v, rec in rows if v == view]
        if failed:
            problems.append(f"{view} view failed ({failed[0].get('error')})")
        else:
            problems.append(f"no {view} view in the manifest")
    if not ok_views:
        return ok_views, "failed", "; ".join(problems) or f"plant {plant_id}: no view"
    if problems:
        return ok_views, "partial", "; ".join(problems) + "; traits of that view are blank"
    return ok_views, "ok", ""


def _plants_table(
    plant_order: Sequence[str],
    view_rows: Mapping[str, list[tuple[str, Mapping[str, Any], Any]]],
    *,
    fuse: str,
) -> pd.DataFrame:
    from sunkit.measure import fuse_plant

    records = []
    for plant_id in plant_order:
        rows = view_rows.get(plant_id, [])
        ok_views, status, error = _plant_notes(plant_id, [(v, rec) for v, rec, _ in rows])
        measurements = [m for _, _, m in rows if m is not None]  # fuse_plant ignores failed views
        record: dict[str, Any] = {"plant_id": plant_id}
        if any(rec.get("status") == "ok" for _, rec, _ in rows):
            try:
                record.update(_jsonable(fuse_plant(measurements, fuse=fuse).to_dict()))
            except _DOCUMENTED_ERRORS as exc:
                status, error = "failed", f"fusion failed: {type(exc).__name__}: {exc}"
        fused_status = record.pop("status", None)
        fused_error = record.pop("error", None)
        if status == "ok" and fused_status not in (None, "", "ok"):
            status = str(fused_status)
        if fused_error:
            error = "; ".join(e for e in (error, str(fused_error)) if e)
        record["plant_id"] = plant_id
        record["n_views"] = len(ok_views)
        record["status"] = status
        record["error"] = error
        records.append(record)
    columns = _ordered_columns(records, PLANT_COLUMNS)
    if "n_views" in columns:  # bookkeeping columns last
        columns = [c for c in columns if c not in ("n_views", "status", "error")] + ["n_views", "status", "error"]
    plants = pd.DataFrame([{c: rec.get(c) for c in columns} for rec in records], columns=columns)
    for column in PLANT_COLUMNS[1:]:
        plants[column] = pd.to_numeric(plants[column], errors="coerce").astype(float)
    return plants


# ----------------------------------------------------------------------------------------------
# The run
# ----------------------------------------------------------------------------------------------
_CODE_PARTS = ("io", "cloud", "measure", "seg", "batch.py")


def code_fingerprint() -> str:
    """SHA-256 over the source of the modules that shape a view measurement.

    Covers ``sunkit/io``, ``sunkit/cloud``, ``sunkit/measure``, ``sunkit/seg`` and this module, so a
    resumed run never mixes results of different code (an edited checkout, another version).
    """
    root = Path(sunkit.__file__).resolve().parent
    digest = hashlib.sha256()
    for part in _CODE_PARTS:
        where = root / part
        files = sorted(where.rglob("*.py")) if where.is_dir() else [where]
        for path in files:
            if path.is_file():
                digest.update(path.relative_to(root).as_posix().encode() + b"\0")
                digest.update(path.read_bytes())
    return digest.hexdigest()


def _resolved_config(config: Any) -> Any:
    if config is not None:
        return config
    from sunkit import measure

    cls = getattr(measure, "MeasureConfig", None)
    return cls() if callable(cls) else None


def _config_dict(config: Any) -> Any:
    if config is None:
        return None
    if dataclasses.is_dataclass(config) and not isinstance(config, type):
        return _jsonable(dataclasses.asdict(config))
    if hasattr(config, "to_dict"):
        return _jsonable(config.to_dict())
    if isinstance(config, Mapping):
        return _jsonable(dict(config))
    return repr(config)


def _default_weights() -> str | None:
    from sunkit.seg import predict

    for name in ("DEFAULT_WEIGHTS", "default_weights"):
        value = getattr(predict, name, None)
        if callable(value):
            value = value()
        if value:
            return str(value)
    return None


def _check_options(masks: str, fuse: str, workers: int) -> None:
    if masks not in MASK_SOURCES:
        raise ValidationError(f"masks must be one of {', '.join(MASK_SOURCES)}, got {masks!r}")
    if fuse not in FUSE_MODES:
        raise ValidationError(f"fuse must be one of {', '.join(FUSE_MODES)}, got {fuse!r}")
    if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or workers < 1:
        raise ValidationError(f"workers must be a positive integer, got {workers!r}")


def run_measure(
    samples_csv: str | os.PathLike[str],
    out_dir: str | os.PathLike[str],
    *,
    masks: str = "labels",
    weights: str | os.PathLike[str] | None = None,
    fuse: str = "front",
    workers: int = 1,
    scheduler: str | None = None,
    resume: bool = False,
    progress: bool = True,
    config: Any = None,
    polygons: bool = False,
    command: Sequence[str] | str | None = None,
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Measure every capture of a manifest; write ``views.csv``, ``plants.csv`` and ``provenance.json``.

    Parameters
    ----------
    samples_csv : str or PathLike
        ``samples.csv`` manifest (``shared/DATA_CONTRACT.md``).
    out_dir : str or PathLike
        Output folder (created when missing).
    masks : {"labels", "model"}, keyword-only
        Masks from the label polygons (oracle segmentation) or from the segmentation model.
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
    config : optional, keyword-only
        Measurement configuration passed to :func:`sunkit.measure.measure_view` (default: its
        defaults); recorded in the provenance and in each capture's fingerprint.
    polygons : bool, keyword-only
        With ``masks="labels"``, pass the label polygons to ``measure_view`` as sub-pixel outlines
        (default False: masks only, the setting ``benchmarks/accuracy_measure.py`` reports by default).
    command : sequence of str or str, keyword-only
        Command line to record in the provenance (default ``sys.argv``).

    Returns
    -------
    views : pandas.DataFrame
        One row per manifest row, in manifest order: ``plant_id, view, diameter_mm, thickness_mm,
        n_points, status, error``, the measurement's extra columns, then the manifest's extra columns
        (``split`` and any other; renamed ``manifest_<name>`` if the name is taken).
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
    started_at = now_utc()
    samples_csv = Path(samples_csv)
    try:
        manifest = _read_manifest(samples_csv)
    except DataFileError as exc:
        raise ManifestError(str(exc)) from None
    weights_path = None
    if masks == "model":
        weights_path = str(weights) if weights is not None else _default_weights()
        if weights_path is not None and not Path(weights_path).is_file():
            raise DataFileError(f"{weights_path}: model weights not found")
    out = Path(out_dir)
    shard_dir = _prepare_out_dir(out, resume=resume)

    hashes = hash_files(p for c in ("color", "depth", "intrinsics", "labels") for p in manifest[c] if p)
    common = {  # what every capture's fingerprint shares
        "sunkit": sunkit.__version__,
        "code_sha256": code_fingerprint(),
        "masks": masks,
        "weights_sha256": hash_files([weights_path])[weights_path] if weights_path else None,
        "config": _config_dict(_resolved_config(config)),
        "polygons": bool(polygons) if masks == "labels" else False,
    }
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
        },
        "weights": weights_path,
        "command": command,
        "started_at": started_at,
    }
    write_provenance(out, **provenance)

    task_options = {"masks": masks, "weights": weights_path, "config": config, "polygons": bool(polygons)}
    existing = read_shards(out) if resume else {}
    records, fingerprints, tasks = _plan(manifest, hashes, common, existing, task_options)
    reused = sum(fp is not None for fp in fingerprints) - len(tasks)
    if resume:
        logger.info("resume: %d of %d captures already measured", reused, len(manifest))

    if not tasks:
        results: Iterable[dict[str, Any]] = ()
    elif scheduler or workers > 1:
        results = _run_dask(tasks, workers=int(workers), scheduler=scheduler)
    else:
        results = _run_serial(tasks)
    transient = _record_results(results, shard_dir, total=len(manifest), todo=len(tasks), progress=progress)

    views, plants = _build_tables(out, manifest, records, fingerprints, transient, fuse=fuse)
    _write_atomic(out / "views.csv", format_table(views))
    _write_atomic(out / "plants.csv", format_table(plants))
    provenance["extra"] = {
        "n_captures": len(views),
        "n_failed": int((views["status"] != "ok").sum()),
        "n_reused": reused,
        "n_plants": len(plants),
    }
    write_provenance(out, collect(**provenance, finished_at=now_utc()))
    return views, plants


def _prepare_out_dir(out: Path, *, resume: bool) -> Path:
    """Create ``out/.shards`` (emptied unless resuming); remove stale tables and temporary files."""
    shard_dir = out / SHARD_DIR
    if not resume and shard_dir.exists():
        shutil.rmtree(shard_dir)
    shard_dir.mkdir(parents=True, exist_ok=True)
    for stale in (out / "views.csv", out / "plants.csv", *shard_dir.glob(".*.tmp")):
        stale.unlink(missing_ok=True)
    return shard_dir


def _plan(
    manifest: pd.DataFrame,
    hashes: Mapping[str, str | None],
    common: Mapping[str, Any],
    existing: Mapping[str, Any],
    task_options: Mapping[str, Any],
) -> tuple[list[dict[str, Any] | None], list[str | None], list[_Task]]:
    """Per manifest row: a failed record (invalid row) or a fingerprint, and the tasks still to run."""
    records: list[dict[str, Any] | None] = [None] * len(manifest)
    fingerprints: list[str | None] = [None] * len(manifest)
    tasks: list[_Task] = []
    for i, row in enumerate(manifest.to_dict("records")):
        if row["row_error"]:
            records[i] = _failed_record(str(row["plant_id"]), str(row["view"]), f"ManifestError: {row['row_error']}")
            logger.warning("row %d failed: %s", row["row"], row["row_error"])
            continue
        fingerprints[i] = fp = _fingerprint(row, hashes, common)
        if fp in existing:
            continue
        paths = {c: str(row[c]) for c in ("color", "depth", "intrinsics", "labels")}
        tasks.append(
            _Task(
                row=int(row["row"]), plant_id=str(row["plant_id"]), view=str(row["view"]), **paths,
                **task_options, fingerprint=fp,
            )
        )
    return records, fingerprints, tasks


def _record_results(
    results: Iterable[dict[str, Any]], shard_dir: Path, *, total: int, todo: int, progress: bool
) -> dict[str, dict[str, Any]]:
    """Write each result's shard as it arrives (before the next is awaited); return the transient ones."""
    transient: dict[str, dict[str, Any]] = {}
    bar = tqdm(total=total, initial=total - todo, desc="measure", unit="capture", disable=not progress)
    with bar, logging_redirect_tqdm() if progress else contextlib.nullcontext():  # warnings above the bar
        for payload in results:
            if payload.get("transient"):
                transient[payload["fingerprint"]] = payload
            else:
                _write_shard(shard_dir, payload)
            record = payload["record"]
            if record.get("status") != "ok":
                logger.warning(
                    "row %d (plant %s, %s view) failed: %s", payload["row"], record["plant_id"], record["view"],
                    record["error"],
                )
            bar.update(1)
    _fsync_dir(shard_dir)
    return transient


def _read_manifest(samples_csv: Path) -> pd.DataFrame:
    """``read_samples(strict=False)``: row problems in ``row_error``; manifest problems raise."""
    from sunkit.io import read_samples

    return read_samples(samples_csv, strict=False)


def _build_tables(
    out: Path,
    manifest: pd.DataFrame,
    records: list[dict[str, Any] | None],
    fingerprints: Sequence[str | None],
    transient: Mapping[str, Mapping[str, Any]],
    *,
    fuse: str,
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Final tables from the shards on disk (so fresh and resumed runs read the same bytes)."""
    shards = read_shards(out)
    measurements: list[Any] = [None] * len(records)
    for i, fp in enumerate(fingerprints):
        if fp is None:
            continue
        payload = shards.get(fp) or transient.get(fp)
        if payload is None:  # cannot happen unless the shard folder was changed under us
            records[i] = _failed_record(
                str(manifest["plant_id"].iloc[i]), str(manifest["view"].iloc[i]), "result lost: no shard written"
            )
            continue
        records[i] = dict(payload["record"])
        if records[i].get("view") in ("front", "side"):
            measurements[i] = _view_from_record(records[i])
    full: list[dict[str, Any]] = [r for r in records if r is not None]
    views = _views_table(full, manifest)

    plant_order = list(dict.fromkeys(str(p) for p in manifest["plant_id"] if str(p)))
    view_rows: dict[str, list[tuple[str, Mapping[str, Any], Any]]] = {}
    for rec, meas in zip(full, measurements, strict=True):
        view_rows.setdefault(str(rec["plant_id"]), []).append((str(rec["view"]), rec, meas))
    plants = _plants_table(plant_order, view_rows, fuse=fuse)
    return views, plants
