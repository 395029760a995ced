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

A view that failed because its two most central heads cost about the same ("target head cannot be
told apart", :data:`sunkit.seg.target.INDISTINCT`) may be settled by the plant's other view in the
same way: :func:`resolve_indistinct` measures it on each of the two heads and takes the one that,
alone of the two, agrees with the plant's other measured views, flagged ``target_by_other_view``
beside ``target_ambiguous``. ``PredictConfig.resolve_indistinct`` switches it on, as it is by default
(``benchmarks/field.md``, "A close call that the plant's other view settles"); it runs before the
runner-up step.

Each second measurement is a shard of its own (the capture's fingerprint and ``runner-up``, or
``close-call:0`` / ``close-call:1``), so a resumed run reads it back instead of measuring it again.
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
from sunkit.seg.target import INDISTINCT

__all__ = ["BY_OTHER_VIEW_FLAG", "RECHOSEN_FLAG", "rechoose_ambiguous", "resolve_indistinct"]

logger = logging.getLogger(__name__)

RECHOSEN_FLAG = "target_rechosen"
"""Flag of a view measured on the runner-up head because the first choice disagreed with the plant's other view."""

BY_OTHER_VIEW_FLAG = "target_by_other_view"
"""Flag of a view whose close call was settled by the plant's other view (:func:`resolve_indistinct`)."""


def _flags(record: Mapping[str, Any]) -> list[str]:
    return [f for f in str(record.get("flags") or "").split(";") if f]


def _views_disagree(record: Mapping[str, Any], others: Sequence[Mapping[str, Any]], fuse: str) -> bool | None:
    """Whether a record's diameter disagrees with the plant's records of the other view (the fusion's
    test, ``views_disagree``); None when the fusion cannot fuse them."""
    views = [ViewMeasurement.from_dict(r) for r in [record, *others]]
    try:
        plant = measure.fuse_plant(views, fuse=fuse)
    except SunkitError:
        return None
    return "views_disagree" in plant.flags.split(";")


def _disagree(record: Mapping[str, Any], others: Sequence[Mapping[str, Any]], fuse: str) -> bool:
    """The views disagree by the fusion's test (a plant it cannot fuse does not)."""
    return _views_disagree(record, others, fuse) is True


def _agrees(record: Mapping[str, Any], others: Sequence[Mapping[str, Any]], fuse: str) -> bool:
    """The views agree by the fusion's test (a plant it cannot fuse does not)."""
    return _views_disagree(record, others, fuse) is False


def _candidates(records: Sequence[Mapping[str, Any]], view: str) -> dict[int, list[Mapping[str, Any]]]:
    """Row index of each measured ``view`` view flagged ``target_ambiguous`` -> its plant's measured views
    of the other kind."""
    others: dict[str, list[Mapping[str, Any]]] = {}
    for rec in records:
        if rec.get("view") not in (view, None) and rec.get("status") == "ok":
            others.setdefault(str(rec["plant_id"]), []).append(rec)
    return {i: others[str(rec["plant_id"])] for i, rec in enumerate(records)
            if rec.get("view") == view and rec.get("status") == "ok" and "target_ambiguous" in _flags(rec)
            and str(rec["plant_id"]) in others}


def _second_opinion(out: Path, manifest: pd.DataFrame, i: int, fingerprint: str, tag: str,
                    make_task: Callable[[Mapping[str, Any], str], MeasureTask], **changes: Any) -> tuple[str, dict]:
    """``(fingerprint, shard payload)`` of row ``i`` measured again with the task's fields ``changes``;
    read back from its shard (the row's fingerprint and ``tag``) when a run measured it before."""
    shard_dir = Path(out) / SHARD_DIR
    fp = hashlib.sha256(f"{fingerprint}:{tag}".encode()).hexdigest()
    path = shard_dir / f"{fp}.json"
    payload = read_shard(path) if path.is_file() else None
    if payload is None:
        payload = measure_task(dataclasses.replace(make_task(manifest.iloc[i].to_dict(), fp), **changes))
        write_shard(shard_dir, payload)
    return fp, payload


def _take(out: Path, manifest: pd.DataFrame, records: list[dict[str, Any]], i: int, fp: str, payload: Mapping[str, Any],
          flag: str) -> None:
    """Row ``i``'s record replaced by a second opinion's (``payload``), flagged ``target_ambiguous`` and
    ``flag``; its geometry file rewritten."""
    second = dict(payload["record"])
    flags = _flags(second)
    second["flags"] = ";".join(flags + [f for f in ("target_ambiguous", flag) if f not in flags])
    records[i] = second
    if payload.get("geometry") is not None:
        write_row_geometry(out, int(manifest["row"].iloc[i]), fp, second, payload)


def rechoose_ambiguous(
    out: Path,
    manifest: pd.DataFrame,
    records: list[dict[str, Any]],
    fingerprints: Sequence[str | None],
    make_task: Callable[[Mapping[str, Any], str], MeasureTask],
    *,
    fuse: str,
    view: str = "front",
) -> list[dict[str, Any]]:
    """The run's records with each disagreeing ambiguous ``view`` view (front, or side) replaced by its
    runner-up where that agrees with the plant's other view.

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
    view : {"front", "side"}, keyword-only
        Which views are measured again (``PredictConfig.rechoose_ambiguous`` for fronts,
        ``rechoose_ambiguous_side`` for side views).

    Returns
    -------
    list of dict
        ``records``, with the rows whose runner-up was taken replaced (the list is a copy).
    """
    records = list(records)
    todo = {i: others for i, others in _candidates(records, view).items()
            if fingerprints[i] is not None and _disagree(records[i], others, fuse)}
    taken = 0
    for i, others in todo.items():
        fp, payload = _second_opinion(out, manifest, i, fingerprints[i], "runner-up", make_task, runner_up=True)
        second = dict(payload["record"])
        if second.get("status") != "ok" or _disagree(second, others, fuse):
            continue
        # the runner-up's own choice is no close call; the row keeps that its first one was
        _take(out, manifest, records, i, fp, payload, RECHOSEN_FLAG)
        taken += 1
    if todo:
        logger.info("ambiguous %s views that disagreed with the plant's other view: %d; runner-up taken: %d",
                    view, len(todo), taken)
    return records


def _indistinct(records: Sequence[Mapping[str, Any]]) -> dict[int, list[Mapping[str, Any]]]:
    """Row index of each view that failed as indistinct -> its plant's other measured views, where
    these include one of the other kind (a front for a side, a side for a front)."""
    measured: dict[str, list[tuple[int, Mapping[str, Any]]]] = {}
    for i, rec in enumerate(records):
        if rec.get("status") == "ok":
            measured.setdefault(str(rec["plant_id"]), []).append((i, rec))
    out = {}
    for i, rec in enumerate(records):
        if rec.get("status") != "ok" and INDISTINCT in str(rec.get("error") or ""):
            others = [r for j, r in measured.get(str(rec["plant_id"]), []) if j != i]
            if any(r.get("view") != rec.get("view") for r in others):
                out[i] = others
    return out


def resolve_indistinct(
    out: Path,
    manifest: pd.DataFrame,
    records: list[dict[str, Any]],
    fingerprints: Sequence[str | None],
    make_task: Callable[[Mapping[str, Any], str], MeasureTask],
    *,
    fuse: str,
) -> list[dict[str, Any]]:
    """The run's records with each view that failed as indistinct replaced by the one of its two closest
    heads that alone agrees with the plant's other measured views (module docstring).

    Parameters and returns as :func:`rechoose_ambiguous`; a replaced record is flagged
    ``target_ambiguous`` and :data:`BY_OTHER_VIEW_FLAG`.
    """
    records = list(records)
    todo = {i: others for i, others in _indistinct(records).items() if fingerprints[i] is not None}
    taken = 0
    for i, others in todo.items():
        agreeing = []
        for rank in (0, 1):
            fp, payload = _second_opinion(out, manifest, i, str(fingerprints[i]), f"close-call:{rank}", make_task,
                                          close_call=True, runner_up=bool(rank))
            rec = payload["record"]
            if rec.get("status") == "ok" and _agrees(rec, others, fuse):
                agreeing.append((fp, payload))
        if len(agreeing) == 1:
            _take(out, manifest, records, i, *agreeing[0], BY_OTHER_VIEW_FLAG)
            taken += 1
    if todo:
        logger.info("views that failed as indistinct beside a measured view: %d; settled by it: %d", len(todo), taken)
    return records
