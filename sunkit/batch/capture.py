"""Measure one capture from its files: masks from the label polygons or the model, then the geometry.

:func:`measure_capture` reads one manifest row's files (``data_manifests/CONTRACT.md``), makes the
``(2, H, W)`` class masks and hands them to :func:`sunkit.measure.measure_view`.
:func:`measure_task` wraps it for the batch runner: it never raises for a bad capture and returns
the capture's shard payload (:mod:`sunkit.batch.shards`). The segmentation predictor of
``masks="model"`` is loaded once per process and reused.
"""

from __future__ import annotations

import dataclasses
import logging
import os
import traceback
from typing import Any

import numpy as np
from threadpoolctl import threadpool_limits

from sunkit import measure
from sunkit.batch.shards import SHARD_SCHEMA, to_jsonable
from sunkit.errors import MeasurementError, SunkitError, ValidationError
from sunkit.io import LabelInstance, rasterize_labels, read_capture, read_labels
from sunkit.measure.config import MeasureConfig
from sunkit.measure.results import ViewMeasurement

__all__ = [
    "DEFAULT_MASKS",
    "DOCUMENTED_ERRORS",
    "MASK_SOURCES",
    "MeasureTask",
    "failed_record",
    "masks_from_labels",
    "measure_capture",
    "measure_task",
]

logger = logging.getLogger(__name__)

MASK_SOURCES = ("labels", "model")
"""Where the masks come from: the label polygons (oracle segmentation) or the segmentation model."""
DEFAULT_MASKS = "model"
"""The mask source of :func:`measure_capture`, :func:`sunkit.batch.run_measure` and ``sunkit measure``."""
DOCUMENTED_ERRORS = (SunkitError, OSError, ValueError)
"""Exceptions that mean bad input (the row fails with the exception's name), not a bug."""

_PREDICTORS: dict[str, Any] = {}  # weights path -> predictor, one per process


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


def _predictor(weights: str | None) -> Any:
    """The segmentation predictor for ``weights``, loaded once per process."""
    key = str(weights)
    if key not in _PREDICTORS:
        from sunkit.seg.predict import load_predictor  # torch: only when the model is asked for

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
    masks: str = DEFAULT_MASKS,
    weights: str | os.PathLike[str] | None = None,
    config: MeasureConfig | None = None,
    polygons: bool = False,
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
        mask_stack = np.asarray(_predictor(None if weights is None else str(weights)).predict(capture.color, view=view).masks)
        if mask_stack.shape != (2, height, width):
            raise MeasurementError(
                f"{color}: model masks have shape {mask_stack.shape}, expected (2, {height}, {width})"
            )
        outlines = None
    else:
        raise ValidationError(f"masks must be one of {', '.join(MASK_SOURCES)}, got {masks!r}")
    # looked up on the package at call time, so a replaced sunkit.measure.measure_view is used
    return measure.measure_view(capture, mask_stack, view=view, config=config, polygons=outlines)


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
        ``views.csv`` row: ``ViewMeasurement.to_dict()`` or :func:`failed_record`) and ``traceback``
        (the traceback text of an unexpected error, else ``None``).
    """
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
    except DOCUMENTED_ERRORS as exc:
        record = failed_record(task.plant_id, task.view, f"{type(exc).__name__}: {exc}")
    except Exception as exc:  # noqa: BLE001 - a bug must fail its row only, named and logged
        tb = traceback.format_exc()
        logger.debug("row %d (%s, %s): unexpected error\n%s", task.row, task.plant_id, task.view, tb)
        record = failed_record(task.plant_id, task.view, f"unexpected {type(exc).__name__}: {exc}")
    else:
        record = to_jsonable(measurement.to_dict())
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
