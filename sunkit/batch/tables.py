"""The ``views.csv`` and ``plants.csv`` tables of a measurement run and their fixed CSV formatting.

``views.csv`` has one row per manifest row, in manifest order: the contract's first columns
(:data:`VIEW_COLUMNS`), the measurement's extra columns, then the manifest's own extra columns.
``plants.csv`` has one row per plant in order of first appearance, fused from its views
(:func:`sunkit.measure.fuse_plant`, which ignores failed views), plus ``n_views`` (views measured),
``status`` and ``error``: ``ok`` when both views were measured; ``partial`` when one view is missing
from the manifest or failed, in which case the plant still gets the traits its remaining view gives
(a front view alone: ``diameter_mm`` = ``diameter_front_mm``, ``thickness_mm`` and
``diameter_side_mm`` blank; a side view alone: ``thickness_mm``, ``diameter_side_mm`` and
``diameter_mm``) and ``error`` says which view is missing and why; ``failed`` when no view could be
measured (all traits blank). Both are written by :func:`format_table` (floats rounded to their
meaning: 0.01 mm, 0.01 degree, 4 significant digits for ratios), so the same records always give the
same bytes. Lengths are in millimetres. Both carry each trait's standard uncertainty
(``diameter_u_mm``, ``thickness_u_mm``; :mod:`sunkit.measure.uncertainty`). ``views.csv`` also
carries what occlusion did to each view (``outline_hidden_fraction``, ``outline_visible_arc``,
``mask_split_fraction``; :class:`sunkit.measure.ViewMeasurement`), ``plants.csv`` which view's
diameter the plant took and why (``diameter_source``, ``diameter_reason``;
:func:`sunkit.measure.fuse_plant`).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pandas as pd

from sunkit import measure
from sunkit.batch.capture import DOCUMENTED_ERRORS
from sunkit.batch.shards import to_jsonable
from sunkit.measure.results import ViewMeasurement

__all__ = [
    "FUSE_MODES",
    "PLANT_COLUMNS",
    "VIEW_COLUMNS",
    "build_tables",
    "column_unit",
    "format_table",
    "plants_table",
    "round_to_unit",
    "views_table",
]

FUSE_MODES = ("front", "mean", "max")
"""Fusion rules of a plant's front and side diameters (see :func:`sunkit.measure.fuse_plant`)."""
VIEW_COLUMNS = ("plant_id", "view", "diameter_mm", "thickness_mm", "n_points", "status", "error")
"""The contract's first columns of ``views.csv``; extra measurement columns and the manifest's own
extra columns follow."""
PLANT_COLUMNS = ("plant_id", "diameter_mm", "thickness_mm", "diameter_front_mm", "diameter_side_mm")
"""The contract's first columns of ``plants.csv``; fusion extras, ``n_views``, ``status`` and
``error`` follow."""

_FLOAT_FORMAT = "%.10g"
_MANIFEST_INTERNAL = ("row", "plant_id", "view", "color", "depth", "intrinsics", "labels", "row_error")
_UNIT_SUFFIXES = (("_mm", "mm"), ("_deg", "deg"), ("_pct", "%"))
_DECIMALS = {"mm": 2, "deg": 2, "%": 2}  # 0.01 mm, 0.01 degree, 0.01 percent point
_SIGNIFICANT = 4  # ratios and other dimensionless numbers
_LONG_VALUE_COLUMNS = ("value", "uncertainty")


def column_unit(name: str) -> str:
    """The unit a column's name carries: ``mm``, ``deg`` or ``%`` by its suffix, else ``1`` (a ratio).

    Parameters
    ----------
    name : str
        Column name, e.g. ``diameter_u_mm``, ``tilt_camera_deg``, ``view_diff_pct``, ``fill_fraction``.

    Returns
    -------
    str
        ``mm``, ``deg``, ``%`` or ``1``.
    """
    for suffix, unit in _UNIT_SUFFIXES:
        if name.endswith(suffix):
            return unit
    return "1"


def round_to_unit(value: float, unit: str) -> float:
    """A float rounded to what it means: lengths to 0.01 mm, angles to 0.01 degree, percentages to
    0.01, anything else (ratios, fractions) to 4 significant digits.

    Parameters
    ----------
    value : float
        The number (NaN and infinities are returned unchanged).
    unit : str
        ``mm``, ``deg``, ``%`` or anything else (dimensionless).

    Returns
    -------
    float
        The rounded number (``-0.0`` becomes ``0.0``).

    Examples
    --------
    >>> round_to_unit(182.374999, "mm"), round_to_unit(0.980606, "1"), round_to_unit(-0.001, "deg")
    (182.37, 0.9806, 0.0)
    """
    v = float(value)
    if not math.isfinite(v):
        return v
    if unit in _DECIMALS:
        return round(v, _DECIMALS[unit]) + 0.0
    return float(f"{v:.{_SIGNIFICANT}g}") + 0.0


def _format_cell(value: Any, unit: str = "1") -> str:
    if value is None or value is pd.NA:
        return ""
    if isinstance(value, (bool, np.bool_)):
        return "true" if value else "false"
    if isinstance(value, (float, np.floating)):
        return "" if math.isnan(value) else _FLOAT_FORMAT % round_to_unit(value, unit)
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (list, tuple)):
        return ";".join(_format_cell(v, unit) for v in value)
    if isinstance(value, Mapping):
        return json.dumps(to_jsonable(value), sort_keys=True)
    return str(value)


def format_table(df: pd.DataFrame) -> str:
    """CSV text of a table with deterministic formatting (what ``views.csv``, ``plants.csv`` and
    ``observations.csv`` hold).

    Floats are rounded to their meaning (:func:`round_to_unit`) by the unit their column's name
    carries (:func:`column_unit`: ``_mm`` to 0.01 mm, ``_deg`` to 0.01 degree, ``_pct`` to 0.01,
    other floats to 4 significant digits); in a long table (one with a ``unit`` column) the
    ``value`` and ``uncertainty`` cells by their row's unit. They are then written with ``%.10g``
    (no trailing zeros), blank for NaN/None; integers as integers (also in a column that has
    blanks), booleans as ``true``/``false``, lists joined with ``;``; text unchanged (the manifest's
    own columns are text, so they pass through as read); ``\\n`` line endings.

    Parameters
    ----------
    df : pandas.DataFrame
        The table.

    Returns
    -------
    str
        CSV text with a header line, no index.
    """
    text = df.copy()
    row_units = [str(u) for u in df["unit"].tolist()] if "unit" in df.columns else None
    for column in text.columns:
        name = str(column)
        if row_units is not None and name in _LONG_VALUE_COLUMNS:
            cells = [_format_cell(v, u) for v, u in zip(df[column].tolist(), row_units, strict=True)]
        else:
            unit = column_unit(name)
            cells = [_format_cell(v, unit) for v in df[column].tolist()]
        text[column] = cells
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


def views_table(records: Sequence[Mapping[str, Any]], manifest: pd.DataFrame) -> pd.DataFrame:
    """The ``views.csv`` table: one row per record, then the manifest's extra columns.

    Parameters
    ----------
    records : sequence of mapping
        One ``views.csv`` record per manifest row, in manifest order (lengths in mm).
    manifest : pandas.DataFrame
        ``sunkit.io.read_samples(..., strict=False)`` output; its columns other than the contract's
        (``split`` and any other) are appended, renamed ``manifest_<name>`` if the name is taken.

    Returns
    -------
    pandas.DataFrame
        :data:`VIEW_COLUMNS`, the records' other keys (those of ok rows first), the manifest extras;
        ``diameter_mm``/``thickness_mm`` float, ``n_points`` nullable integer.
    """
    columns = _ordered_columns(records, VIEW_COLUMNS)
    views = pd.DataFrame([{c: rec.get(c) for c in columns} for rec in records], columns=columns)
    for column in ("diameter_mm", "thickness_mm"):
        views[column] = pd.to_numeric(views[column], errors="coerce").astype(float)
    views["n_points"] = pd.array(
        [None if v is None or (isinstance(v, float) and math.isnan(v)) else int(v) for v in views["n_points"]],
        dtype="Int64",
    )
    if "frame" in manifest.columns and (manifest["frame"].astype(str) != "").any():
        _add_frame_summary(views)
    for column in manifest.columns:
        if column in _MANIFEST_INTERNAL:
            continue
        name = column if column not in views.columns else f"manifest_{column}"
        views[name] = manifest[column].to_numpy()
    return views


def _add_frame_summary(views: pd.DataFrame) -> None:
    """With a ``frame`` column in the manifest: per ``(plant_id, view)``, the number of frames
    measured and each trait's median and spread (sample standard deviation, mm; blank for one
    frame) over them, on every row of the group (what the plant's fusion uses)."""
    ok = views["status"] == "ok"
    keys = list(zip(views["plant_id"].astype(str), views["view"].astype(str), strict=True))
    groups: dict[tuple[str, str], list[int]] = {}
    for i, key in enumerate(keys):
        if ok.iloc[i]:
            groups.setdefault(key, []).append(i)
    columns: dict[str, list[Any]] = {"view_n_frames": []}
    for trait in ("diameter", "thickness"):
        columns[f"view_{trait}_median_mm"] = []
        columns[f"view_{trait}_spread_mm"] = []
    for key in keys:
        idx = groups.get(key, [])
        columns["view_n_frames"].append(len(idx))
        for trait in ("diameter", "thickness"):
            values = views[f"{trait}_mm"].to_numpy(dtype=float)[idx] if idx else np.zeros(0)
            values = values[np.isfinite(values)]
            columns[f"view_{trait}_median_mm"].append(float(np.median(values)) if len(values) else None)
            columns[f"view_{trait}_spread_mm"].append(float(np.std(values, ddof=1)) if len(values) > 1 else None)
    for name, values in columns.items():
        views[name] = values


def _plant_notes(
    plant_id: str, rows: Sequence[tuple[str, Mapping[str, Any]]]
) -> tuple[list[str], str, str]:
    """Views measured, status and error text of one plant from its (view, record) rows."""
    ok_views = list(dict.fromkeys(view for view, rec in rows if rec.get("status") == "ok"))  # frames: one view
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


def plants_table(
    plant_order: Sequence[str],
    view_rows: Mapping[str, list[tuple[str, Mapping[str, Any], ViewMeasurement | None]]],
    *,
    fuse: str,
) -> pd.DataFrame:
    """The ``plants.csv`` table: each plant's views fused (see the module docstring for ``status``).

    Parameters
    ----------
    plant_order : sequence of str
        Plant ids in output order.
    view_rows : mapping of str to list of (str, mapping, ViewMeasurement or None)
        Per plant id: ``(view, views.csv record, measurement)`` of each of its rows (measurement
        ``None`` for a row that is not a front or side view).
    fuse : {"front", "mean", "max"}, keyword-only
        Diameter fusion rule (:func:`sunkit.measure.fuse_plant`).

    Returns
    -------
    pandas.DataFrame
        :data:`PLANT_COLUMNS` (float, mm), the fusion's other columns, ``n_views``, ``status``,
        ``error``.
    """
    records = []
    for plant_id in plant_order:
        rows = view_rows.get(plant_id, [])
        ok_views, status, error = _plant_notes(plant_id, [(v, rec) for v, rec, _ in rows])
        measurements = [m for _, _, m in rows if m is not None]  # fuse_plant ignores failed views
        record: dict[str, Any] = {"plant_id": plant_id}
        if any(rec.get("status") == "ok" for _, rec, _ in rows):
            try:
                record.update(to_jsonable(measure.fuse_plant(measurements, fuse=fuse).to_dict()))
            except DOCUMENTED_ERRORS as exc:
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


def build_tables(
    records: Sequence[Mapping[str, Any]], manifest: pd.DataFrame, *, fuse: str
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """``views.csv`` and ``plants.csv`` tables from one record per manifest row.

    Parameters
    ----------
    records : sequence of mapping
        One ``views.csv`` record per manifest row, in manifest order, as JSON gives them back (no
        pickle): ``ViewMeasurement.to_dict()`` or a failed record.
    manifest : pandas.DataFrame
        ``sunkit.io.read_samples(..., strict=False)`` output.
    fuse : {"front", "mean", "max"}, keyword-only
        Diameter fusion rule.

    Returns
    -------
    views, plants : pandas.DataFrame
        See :func:`views_table` and :func:`plants_table`.
    """
    views = views_table(records, manifest)
    plant_order = list(dict.fromkeys(str(p) for p in manifest["plant_id"] if str(p)))
    view_rows: dict[str, list[tuple[str, Mapping[str, Any], ViewMeasurement | None]]] = {}
    for rec in records:
        # fusion needs the measurement back; a row of an unknown view has none
        meas = ViewMeasurement.from_dict(rec) if rec.get("view") in ("front", "side") else None
        view_rows.setdefault(str(rec["plant_id"]), []).append((str(rec["view"]), rec, meas))
    plants = plants_table(plant_order, view_rows, fuse=fuse)
    return views, plants
