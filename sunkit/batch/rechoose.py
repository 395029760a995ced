"""A second opinion on a close call: the runner-up head of an ambiguous front view.

A front view whose first pass saw two heads of about the same cost carries ``target_ambiguous``
(:mod:`sunkit.seg.target`). When its diameter then disagrees with the plant's side view
(``views_disagree``, the fusion's own test, :func:`sunkit.measure.fuse_plant`), the two views may
be of two different heads. :func:`rechoose_ambiguous` measures that front capture again on the head
the target rule ranked second (:func:`sunkit.seg.target.choose_runner_up`) and, when the runner-up
agrees with the side view by the same test, takes it: the row's record becomes the runner-up's,
flagged ``target_rechosen`` beside ``target_ambiguous``, and its ``geometry/<row>.json`` is
rewritten. Otherwise the first choice stays. ``PredictConfig.rechoose_ambiguous`` switches it on
(``benchmarks/field.md``, "The runner-up of an ambiguous front").

Each second measurement is a shard of its own (the capture's fingerprint and ``runner-up``), so a
resumed run reads it back instead of measuring it again.
"""

from __future__ import annotations

import dataclasses
import hashlib
import logging
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import pandas as pd

from sunkit import measure
from sunkit.batch.capture import MeasureTask, measure_task
from sunkit.batch.shards import SHARD_DIR, read_shard, write_row_geometry, write_shard
from sunkit.errors import SunkitError
from sunkit.measure.results import ViewMeasurement

__all__ = ["RECHOSEN_FLAG", "rechoose_ambiguous"]

logger = logging.getLogger(__name__)

RECHOSEN_FLAG = "target_rechosen"
"""Flag of a front view measured on the runner-up head because the first choice disagreed with the side."""


def _flags(record: Mapping[str, Any]) -> list[str]:
    return [f for f in str(record.get("flags") or "").split(";") if f]


def _disagree(front: Mapping[str, Any], sides: Sequence[Mapping[str, Any]], fuse: str) -> bool:
    """Whether a front record's diameter disagrees with the plant's side records (the fusion's test)."""
    views = [ViewMeasurement.from_dict(r) for r in [front, *sides]]
    try:
        plant = measure.fuse_plant(views, fuse=fuse)
    except SunkitError:
        return False
    return "views_disagree" in plant.flags.split(";")


def _candidates(records: Sequence[Mapping[str, Any]]) -> dict[int, list[Mapping[str, Any]]]:
    """Row index of each measured front view flagged ``target_ambiguous`` -> its plant's measured side views."""
    sides: dict[str, list[Mapping[str, Any]]] = {}
    for rec in records:
        if rec.get("view") == "side" and rec.get("status") == "ok":
            sides.setdefault(str(rec["plant_id"]), []).append(rec)
    return {i: sides[str(rec["plant_id"])] for i, rec in enumerate(records)
            if rec.get("view") == "front" and rec.get("status") == "ok" and "target_ambiguous" in _flags(rec)
            and str(rec["plant_id"]) in sides}


def rechoose_ambiguous(
    out: Path,
    manifest: pd.DataFrame,
    records: list[dict[str, Any]],
    fingerprints: Sequence[str | None],
    make_task: Callable[[Mapping[str, Any], str], MeasureTask],
    *,
    fuse: str,
) -> list[dict[str, Any]]:
    """The run's records with each disagreeing ambiguous front replaced by its runner-up where that agrees.

    Parameters
    ----------
    out : Path
        The run's output folder (its shards and geometry files).
    manifest : pandas.DataFrame
        The manifest, in the order of ``records`` (``row`` column: the rows' numbers).
    records : list of dict
        One ``views.csv`` record per manifest row (:func:`sunkit.batch.shards.gather_records`).
    fingerprints : sequence of str or None
        The rows' fingerprints (None for a row that was not measured).
    make_task : callable
        ``(manifest row, fingerprint) -> MeasureTask`` of the run.
    fuse : str, keyword-only
        The run's fusion rule.

    Returns
    -------
    list of dict
        ``records``, with the rows whose runner-up was taken replaced (the list is a copy).
    """
    records = list(records)
    todo = {i: sides for i, sides in _candidates(records).items()
            if fingerprints[i] is not None and _disagree(records[i], sides, fuse)}
    shard_dir = Path(out) / SHARD_DIR
    taken = 0
    for i, sides in todo.items():
        fp = hashlib.sha256(f"{fingerprints[i]}:runner-up".encode()).hexdigest()
        path = shard_dir / f"{fp}.json"
        payload = read_shard(path) if path.is_file() else None
        if payload is None:
            row = manifest.iloc[i].to_dict()
            payload = measure_task(dataclasses.replace(make_task(row, fp), runner_up=True))
            write_shard(shard_dir, payload)
        second = dict(payload["record"])
        if second.get("status") != "ok" or _disagree(second, sides, fuse):
            continue
        # the runner-up's own choice is no close call; the row keeps that its first one was
        flags = _flags(second)
        second["flags"] = ";".join(flags + [f for f in ("target_ambiguous", RECHOSEN_FLAG) if f not in flags])
        records[i] = second
        taken += 1
        if payload.get("geometry") is not None:
            write_row_geometry(out, int(manifest["row"].iloc[i]), fp, second, payload)
    if todo:
        logger.info("ambiguous fronts that disagreed with their side view: %d; runner-up taken: %d", len(todo), taken)
    return records
