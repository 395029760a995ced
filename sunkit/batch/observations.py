"""``observations.csv``: every measured number of a run as one tidy row (the PlantCV convention).

One row per observation, in long format: ``plant_id, view, frame, trait, value, unit, uncertainty,
method, flags``. For each plant (in ``plants.csv`` order) come the rows of its measured views (in
``views.csv`` order; ``frame`` is the manifest's ``frame`` column where it has a number, as
``sunkit import realsense`` writes it, else the capture's position among the plant's captures of
that view, from 1) and then its fused rows (``view`` = ``fused``, ``frame`` blank):

- a view: ``diameter`` and ``thickness`` (mm, with their standard uncertainty), ``tilt_camera``
  and ``tilt_horizontal`` (degrees, no uncertainty); ``method`` is the view's chain
  (``views.csv``'s ``method``), ``flags`` its quality flags;
- the plant: ``diameter`` (``method`` ``fuse=<rule>``) and ``thickness`` (``fuse=side``) with their
  uncertainties and the plant's flags.

A number that was not measured (a failed view, a withheld thickness, a front view's thickness) has
no row. Values and uncertainties are rounded to their unit by :func:`sunkit.batch.format_table`
(0.01 mm, 0.01 degree), so the same tables always give the same bytes.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import pandas as pd

from sunkit.batch.shards import write_atomic
from sunkit.batch.tables import format_table

__all__ = ["OBSERVATION_COLUMNS", "OUTPUT_FILES", "observations_table", "write_tables"]

OBSERVATION_COLUMNS = ("plant_id", "view", "frame", "trait", "value", "unit", "uncertainty", "method", "flags")
"""The columns of ``observations.csv``."""
OUTPUT_FILES = ("views.csv", "plants.csv", "observations.csv")
"""The tables a measurement run writes (:func:`write_tables`)."""

# (trait, value column, unit, uncertainty column or None) of a view row
_VIEW_TRAITS = (
    ("diameter", "diameter_mm", "mm", "diameter_u_mm"),
    ("thickness", "thickness_mm", "mm", "thickness_u_mm"),
    ("tilt_camera", "tilt_camera_deg", "deg", None),
    ("tilt_horizontal", "tilt_horizontal_deg", "deg", None),
)
_PLANT_TRAITS = (("diameter", "diameter_mm", "diameter_u_mm"), ("thickness", "thickness_mm", "thickness_u_mm"))


def _number(row: dict[str, Any], column: str | None) -> float:
    if column is None:
        return float("nan")
    v = row.get(column)
    try:
        v = float(v)
    except (TypeError, ValueError):
        return float("nan")
    return v


def _frame(row: dict[str, Any], position: int) -> int:
    """The manifest's frame number of a views row when it has one, else ``position``."""
    given = row.get("frame")
    try:
        number = float(given)
    except (TypeError, ValueError):
        return position
    return int(number) if math.isfinite(number) and number == int(number) else position


def _text(row: dict[str, Any], column: str) -> str:
    v = row.get(column)
    return "" if v is None or (isinstance(v, float) and math.isnan(v)) else str(v)


def observations_table(views: pd.DataFrame, plants: pd.DataFrame) -> pd.DataFrame:
    """The long table of a run's observations (see the module docstring for the rows).

    Parameters
    ----------
    views : pandas.DataFrame
        ``views.csv`` (:func:`sunkit.batch.tables.views_table`): ``plant_id``, ``view``, ``status``,
        the traits in mm and degrees, their ``_u_mm`` uncertainties, ``method``, ``flags``.
    plants : pandas.DataFrame
        ``plants.csv`` (:func:`sunkit.batch.tables.plants_table`): ``plant_id``, ``diameter_mm``,
        ``thickness_mm``, their ``_u_mm`` uncertainties, ``fuse``, ``flags``.

    Returns
    -------
    pandas.DataFrame
        :data:`OBSERVATION_COLUMNS`; ``value`` and ``uncertainty`` float (in ``unit``; uncertainty
        NaN where none is stated), ``frame`` a nullable integer (blank for fused rows).
    """
    view_rows: dict[str, list[dict[str, Any]]] = {}
    frames: dict[tuple[str, str], int] = {}
    for row in views.to_dict("records"):
        pid, view = _text(row, "plant_id"), _text(row, "view")
        frames[(pid, view)] = position = frames.get((pid, view), 0) + 1
        frame = _frame(row, position)
        if row.get("status") != "ok":
            continue
        for trait, column, unit, u_column in _VIEW_TRAITS:
            value = _number(row, column)
            if math.isfinite(value):
                view_rows.setdefault(pid, []).append({
                    "plant_id": pid, "view": view, "frame": frame, "trait": trait, "value": value, "unit": unit,
                    "uncertainty": _number(row, u_column), "method": _text(row, "method"),
                    "flags": _text(row, "flags"),
                })
    out: list[dict[str, Any]] = []
    for row in plants.to_dict("records"):
        pid = _text(row, "plant_id")
        out += view_rows.get(pid, [])
        for trait, column, u_column in _PLANT_TRAITS:
            value = _number(row, column)
            if math.isfinite(value):
                method = f"fuse={_text(row, 'fuse')}" if trait == "diameter" else "fuse=side"
                out.append({
                    "plant_id": pid, "view": "fused", "frame": None, "trait": trait, "value": value, "unit": "mm",
                    "uncertainty": _number(row, u_column), "method": method, "flags": _text(row, "flags"),
                })
    table = pd.DataFrame(out, columns=list(OBSERVATION_COLUMNS))
    table["frame"] = pd.array(table["frame"].tolist(), dtype="Int64")
    for column in ("value", "uncertainty"):
        table[column] = table[column].astype(float)
    return table


def write_tables(out_dir: str | Path, views: pd.DataFrame, plants: pd.DataFrame) -> pd.DataFrame:
    """Write a run's ``views.csv``, ``plants.csv`` and ``observations.csv`` (atomically, fixed formatting).

    Parameters
    ----------
    out_dir : str or Path
        The run's output folder (exists).
    views, plants : pandas.DataFrame
        The tables of :func:`sunkit.batch.tables.build_tables`.

    Returns
    -------
    pandas.DataFrame
        The observations table written.
    """
    out = Path(out_dir)
    observations = observations_table(views, plants)
    for name, table in zip(OUTPUT_FILES, (views, plants, observations), strict=True):
        write_atomic(out / name, format_table(table))
    return observations
