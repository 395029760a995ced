"""Measure one capture from its files: masks from the label polygons or the model, then the geometry.

:func:`measure_capture` reads one manifest row's files (``data_manifests/CONTRACT.md``), makes the
``(2, H, W)`` class masks and hands them to :func:`sunkit.measure.measure_view`.
:func:`measure_task` wraps it for the batch runner: it never raises for a bad capture and returns
the capture's shard payload (:mod:`sunkit.batch.shards`). The segmentation predictor of
``masks="model"`` is loaded once per process and reused.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import os
import threading
import traceback
from typing import Any

import numpy as np
from threadpoolctl import threadpool_limits

from sunkit.batch.edge_crops import measure_members
from sunkit.batch.heads import model_masks, with_heads
from sunkit.batch.shards import SHARD_SCHEMA, to_jsonable
from sunkit.errors import DataFileError, MeasurementError, SunkitError, ValidationError
from sunkit.io import LabelInstance, mask_outlines_px, rasterize_labels, read_capture, read_labels
from sunkit.measure.config import MeasureConfig
from sunkit.measure.results import ViewMeasurement
from sunkit.seg.predict_config import PredictConfig

__all__ = [
    "DEFAULT_MASKS",
    "DOCUMENTED_ERRORS",
    "MASK_SOURCES",
    "MeasureTask",
    "PreparedCapture",
    "failed_record",
    "finish_task",
    "masks_from_labels",
    "measure_capture",
    "measure_task",
    "prepare_task",
]

logger = logging.getLogger(__name__)

MASK_SOURCES = ("labels", "model")
"""Where the masks come from: the label polygons (oracle segmentation) or the segmentation model."""
DEFAULT_MASKS = "model"
"""The mask source of :func:`measure_capture`, :func:`sunkit.batch.run_measure` and ``sunkit measure``."""
DOCUMENTED_ERRORS = (SunkitError, OSError, ValueError)
"""Exceptions that mean bad input (the row fails with the exception's name), not a bug."""

_PREDICTORS: dict[tuple, Any] = {}  # (weights, predictor settings, device, threads) -> predictor, one per process
_PREDICTORS_LOCK = threading.Lock()  # the pipeline's threads ask for it at once: load it once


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


def _read_label_masks(
    labels_path: str | os.PathLike[str], height: int, width: int
) -> tuple[np.ndarray, list[LabelInstance]]:
    instances = read_labels(labels_path, num_classes=2)
    if not instances:
        raise MeasurementError(f"{labels_path}: label file is empty (no instance); nothing to measure")
    return rasterize_labels(instances, height, width, num_classes=2), instances


def _predictor(weights: str | None, predict: PredictConfig | None = None, device: str = "cpu") -> Any:
    """The segmentation predictor for ``weights`` with these settings, loaded once per process."""
    from sunkit.seg.predict import intra_op_threads, load_predictor  # torch: only when the model is asked for

    with intra_op_threads(None) as threads:  # an ONNX Runtime session keeps the threads it was made with
        key = (str(weights), None if predict is None else repr(predict), device, threads)
    with _PREDICTORS_LOCK:
        if key not in _PREDICTORS:
            _PREDICTORS[key] = load_predictor(weights, predict, device=device)
        return _PREDICTORS[key]


def measure_capture(
    color: str | os.PathLike[str],
    depth: str | os.PathLike[str],
    intrinsics: str | os.PathLike[str],
    labels: str | os.PathLike[str] | None = None,
    *,
    plant_id: str,
    view: str,
    masks: str = DEFAULT_MASKS,
    weights: str | os.PathLike[str] | None = None,
    config: MeasureConfig | None = None,
    polygons: bool = False,
    predict: PredictConfig | None = None,
    device: str = "cpu",
    runner_up: bool = False,
    close_call: bool = False,
) -> ViewMeasurement:
    """Measure one capture from its files (one manifest row), raising on unusable input.

    Parameters
    ----------
    color, depth, intrinsics : str or PathLike
        Capture files (contract formats: 8-bit colour, 16-bit depth, intrinsics JSON).
    labels : str or PathLike, optional
        YOLO-seg label file; required when ``masks="labels"``.
    plant_id, view : str, keyword-only
        Identity of the capture (``view`` is ``front`` or ``side``).
    masks : {"model", "labels"}, keyword-only
        Masks from the segmentation model (default, :data:`DEFAULT_MASKS`) or from the label
        polygons.
    weights : str or PathLike, keyword-only
        Model weights for ``masks="model"`` (default: the shipped weights). The predictor is loaded
        once per process and reused.
    config : MeasureConfig, keyword-only
        Passed to :func:`sunkit.measure.measure_view` (default: its defaults).
    polygons : bool, keyword-only
        With ``masks="labels"``, also pass the label polygons to ``measure_view`` (sub-pixel region
        outlines instead of the rasterised masks' pixel cracks).
    predict : PredictConfig, keyword-only
        Predictor settings for ``masks="model"`` (default: the deployed ones).
    device : str, keyword-only
        Torch device of the model for ``masks="model"``.
    runner_up : bool, keyword-only
        With model masks and the ``central`` target, measure the runner-up of the target choice
        (:func:`sunkit.seg.target.choose_runner_up`) instead of its choice.
    close_call : bool, keyword-only
        With model masks and the ``central`` target, measure a close call (the choice, or with
        ``runner_up`` its runner-up) rather than fail it as indistinct
        (:func:`sunkit.batch.rechoose.resolve_indistinct`).

    Returns
    -------
    ViewMeasurement
        As returned by :func:`sunkit.measure.measure_view` (lengths in mm; ``status="failed"`` with a
        reason when the geometry cannot measure).

    Raises
    ------
    DataFileError, CaptureError, IntrinsicsError, LabelError
        Unreadable or contract-breaking input.
    MeasurementError
        Nothing to measure (empty labels, all-zero depth) or the model's masks do not fit the image.
    ValidationError
        ``masks`` is unknown, or ``masks="labels"`` without a label file.
    """
    capture, mask_stack, outlines, heads = _capture_masks(
        color, depth, intrinsics, labels, plant_id=plant_id, view=view, masks=masks, weights=weights,
        polygons=polygons, predict=predict, device=device, runner_up=runner_up, close_call=close_call)
    # measure_view looked up on the package at call time, so a replaced sunkit.measure.measure_view is used
    return with_heads(measure_members(capture, mask_stack, heads, view=view, config=config, polygons=outlines)[0],
                      heads)


def _capture_masks(color, depth, intrinsics, labels, *, plant_id: str, view: str, masks: str, weights,
                   polygons: bool, predict: PredictConfig | None, device: str, runner_up: bool = False,
                   close_call: bool = False):
    """The capture, its ``(2, H, W)`` class masks, the label outlines (or None) and the heads the
    model saw (:func:`sunkit.batch.heads.model_masks`; None with label masks) of
    :func:`measure_capture`: everything before the geometry."""
    heads = None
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
        # (C, H, W) bool; measure_view makes its own bool copy, so no conversion here
        predictor = _predictor(None if weights is None else str(weights), predict, device)
        mask_stack, heads = model_masks(predictor, capture, view, runner_up=runner_up, close_call=close_call)
        if mask_stack.shape != (2, height, width):
            raise MeasurementError(
                f"{color}: model masks have shape {mask_stack.shape}, expected (2, {height}, {width})"
            )
        outlines = None
    else:
        raise ValidationError(f"masks must be one of {', '.join(MASK_SOURCES)}, got {masks!r}")
    return capture, mask_stack, outlines, heads


@dataclasses.dataclass(frozen=True)
class MeasureTask:
    """One capture to measure; picklable, so it travels to Dask workers.

    Attributes
    ----------
    row : int
        Manifest row number (as in ``read_samples``' ``row`` column).
    plant_id, view : str
        Identity of the capture.
    color, depth, intrinsics, labels : str
        Capture files (``labels`` empty when the manifest has none).
    masks : {"model", "labels"}
        Mask source (see :func:`measure_capture`).
    weights : str or None
        Model weights for ``masks="model"``.
    config : MeasureConfig
        Measurement configuration.
    polygons : bool
        Pass the label polygons as sub-pixel outlines (``masks="labels"`` only).
    fingerprint : str
        The capture's fingerprint (SHA-256 hex, the name of its shard).
    predict : PredictConfig or None
        Predictor settings for ``masks="model"`` (None: the deployed ones).
    device : str
        Torch device of the model.
    clouds_dir : str or None
        Also write the capture's clouds as PLY files into this folder
        (:func:`sunkit.cloud.export.write_clouds`, stem the row number); not part of the fingerprint.
    runner_up : bool
        Measure the target choice's runner-up head (:mod:`sunkit.batch.rechoose`).
    close_call : bool
        Measure a close call rather than fail it as indistinct (:mod:`sunkit.batch.rechoose`).
    """

    row: int
    plant_id: str
    view: str
    color: str
    depth: str
    intrinsics: str
    labels: str
    masks: str
    weights: str | None
    config: MeasureConfig
    polygons: bool
    fingerprint: str
    predict: PredictConfig | None = None
    device: str = "cpu"
    clouds_dir: str | None = None
    runner_up: bool = False
    close_call: bool = False


def failed_record(plant_id: str, view: str, error: str) -> dict[str, Any]:
    """The ``views.csv`` record of a capture that could not be measured.

    Parameters
    ----------
    plant_id, view : str
        Identity of the capture.
    error : str
        Why it failed.

    Returns
    -------
    dict
        ``plant_id, view, diameter_mm, thickness_mm, n_points, status, error`` (lengths ``None``,
        ``n_points`` 0, ``status`` ``failed``).
    """
    return {
        "plant_id": plant_id,
        "view": view,
        "diameter_mm": None,
        "thickness_mm": None,
        "n_points": 0,
        "status": "failed",
        "error": error,
    }


def measure_task(task: MeasureTask) -> dict[str, Any]:
    """Measure one capture and return its shard payload; never raises for a bad capture.

    Parameters
    ----------
    task : MeasureTask
        The capture and how to measure it.

    Returns
    -------
    dict
        Shard payload: ``schema``, ``fingerprint``, ``row``, ``plant_id``, ``view``, ``record`` (the
        ``views.csv`` row: ``ViewMeasurement.to_dict()`` or :func:`failed_record`), ``traceback``
        (the traceback text of an unexpected error, else ``None``) and ``geometry``
        (``MeasuredGeometry.to_dict()`` of what the view fitted, mm, camera frame; ``None`` for a
        failed view), which :func:`sunkit.batch.shards.gather_records` writes to
        ``OUT/geometry/<row>.json``; with model masks and a geometry also ``mask_outlines``
        (:func:`sunkit.io.mask_outlines_px`, what the model segmented, for the report's thumbnails).
    """
    with threadpool_limits(limits=1, user_api="blas"):  # same numbers in every mode, no oversubscription
        return finish_task(task, prepare_task(task))


@dataclasses.dataclass(frozen=True)
class PreparedCapture:
    """A capture read and its masks made (:func:`prepare_task`), or why that failed.

    Attributes
    ----------
    capture : Capture or None
        The capture's images and intrinsics.
    masks : (2, H, W) bool or None
        Class masks (label polygons or the model).
    outlines : list of LabelInstance or None
        Label polygons passed as sub-pixel outlines.
    error : str or None
        The row's error (as in :func:`failed_record`) when reading or segmenting failed.
    traceback : str or None
        The traceback text of an unexpected error.
    heads : dict or None
        What the model's first pass saw (``n_heads``, ``ambiguous``); None with label masks.
    """

    capture: Any = None
    masks: Any = None
    outlines: Any = None
    error: str | None = None
    traceback: str | None = None
    heads: dict | None = None


def _failure(task: MeasureTask, exc: Exception) -> tuple[str, str | None]:
    """The row error and (for a bug) traceback text of an exception raised while measuring ``task``."""
    if isinstance(exc, DOCUMENTED_ERRORS):
        return f"{type(exc).__name__}: {exc}", None
    tb = traceback.format_exc()
    logger.debug("row %d (%s, %s): unexpected error\n%s", task.row, task.plant_id, task.view, tb)
    return f"unexpected {type(exc).__name__}: {exc}", tb


def prepare_task(task: MeasureTask) -> PreparedCapture:
    """The first stage of :func:`measure_task`: read the capture and make its masks; never raises for a
    bad capture. Its time goes mostly to image decoding and the model's forward, which release the
    GIL, so several run in threads beside :func:`finish_task` (:func:`sunkit.batch.executors.run_pipelined`).

    Parameters
    ----------
    task : MeasureTask

    Returns
    -------
    PreparedCapture
    """
    try:
        capture, masks, outlines, heads = _capture_masks(
            task.color, task.depth, task.intrinsics, task.labels or None, plant_id=task.plant_id,
            view=task.view, masks=task.masks, weights=task.weights, polygons=task.polygons,
            predict=task.predict, device=task.device, runner_up=task.runner_up, close_call=task.close_call)
    except Exception as exc:  # noqa: BLE001 - a bad input or a bug fails its row only
        error, tb = _failure(task, exc)
        return PreparedCapture(error=error, traceback=tb)
    return PreparedCapture(capture, masks, outlines, heads=heads)


def finish_task(task: MeasureTask, prepared: PreparedCapture) -> dict[str, Any]:
    """The second stage of :func:`measure_task`: the geometry of a prepared capture and the shard
    payload (as :func:`measure_task` returns it); never raises for a bad capture.

    Parameters
    ----------
    task : MeasureTask
    prepared : PreparedCapture
        :func:`prepare_task` of ``task``.

    Returns
    -------
    dict
        The shard payload (:func:`measure_task`).
    """
    measurement = None
    masks = prepared.masks
    tb = prepared.traceback
    geometry = None
    record = None
    if prepared.error is not None:
        record = failed_record(task.plant_id, task.view, prepared.error)
    else:
        try:
            # measure_view looked up on the package at call time, so a replaced one is used
            measured, masks = measure_members(prepared.capture, prepared.masks, prepared.heads, view=task.view,
                                              config=task.config, polygons=prepared.outlines)
            measurement = with_heads(measured, prepared.heads)
        except Exception as exc:  # noqa: BLE001 - a bad input or a bug fails its row only
            error, tb = _failure(task, exc)
            record = failed_record(task.plant_id, task.view, error)
    if task.clouds_dir and prepared.capture is not None:  # a full disk here ends the run, as for any output
        from sunkit.cloud.export import write_clouds

        write_clouds(prepared.capture, masks, task.clouds_dir, stem=str(task.row))
    if measurement is not None:
        record = to_jsonable(measurement.to_dict())
        record["plant_id"] = task.plant_id
        record["view"] = task.view
        record.setdefault("status", "ok")
        record.setdefault("error", None)
        if measurement.geometry is not None:
            geometry = measurement.geometry.to_dict()
    outlines = mask_outlines_px(masks) if geometry is not None and task.masks == "model" else None
    return {
        "schema": SHARD_SCHEMA,
        "fingerprint": task.fingerprint,
        "row": task.row,
        "plant_id": task.plant_id,
        "view": task.view,
        "record": record,
        "traceback": tb,
        "geometry": geometry,
        **({} if outlines is None else {"mask_outlines": outlines}),
    }


def read_view_geometry(path: str | os.PathLike[str]) -> ViewMeasurement:
    """Read one capture's geometry file (``OUT/geometry/<row>.json``) back into its measurement.

    Parameters
    ----------
    path : str or PathLike
        A file written by :func:`sunkit.batch.shards.write_geometry_files`.

    Returns
    -------
    ViewMeasurement
        The ``views.csv`` record with its ``geometry`` (:class:`sunkit.measure.geometry.MeasuredGeometry`:
        outline points, fitted ellipse or band and planes, head axis, uncertainty budgets; mm,
        camera frame).

    Raises
    ------
    DataFileError
        The file is missing or not JSON.
    ValidationError
        The file's content is not a geometry file.
    """
    try:
        doc = json.loads(open(path, encoding="utf-8").read())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise DataFileError(f"{path}: cannot read a geometry file ({exc})") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("record"), dict) or "geometry" not in doc:
        raise ValidationError(f"{path}: expected a JSON object with 'record' and 'geometry'")
    return ViewMeasurement.from_dict({**doc["record"], "geometry": doc["geometry"]})
