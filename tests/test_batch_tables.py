"""The views/plants tables, their deterministic CSV text, and the measurements read back for fusion."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from sunkit.batch import PLANT_COLUMNS, VIEW_COLUMNS, format_table
from sunkit.batch.capture import failed_record
from sunkit.batch.tables import build_tables
from sunkit.errors import ValidationError
from sunkit.measure import ViewMeasurement


def test_format_table_is_deterministic_text():
    df = pd.DataFrame(
        {
            "x_mm": [-0.0, 1 / 3, np.nan, None],
            "n": pd.array([1, None, 3, 4], dtype="Int64"),
            "ok": [True, False, None, "x"],
            "list": [[1, 2], (0.5,), "", None],
        }
    )
    assert format_table(df) == "x_mm,n,ok,list\n0,1,true,1;2\n0.33,,false,0.5\n,3,,\n,4,x,\n"


def _manifest(rows: list[tuple[str, str]]) -> pd.DataFrame:
    n = len(rows)
    return pd.DataFrame({
        "row": range(2, 2 + n), "plant_id": [p for p, _ in rows], "view": [v for _, v in rows],
        "color": ["c"] * n, "depth": ["d"] * n, "intrinsics": ["i"] * n, "labels": ["l"] * n,
        "row_error": [""] * n, "split": ["test"] * n,
    })


def test_build_tables_partial_and_failed_plants():
    front = ViewMeasurement(plant_id="p1", view="front", diameter_mm=150.0, n_points=900).to_dict()
    records = [
        front,
        failed_record("p1", "side", "CaptureError: bad depth"),
        failed_record("p2", "front", "DataFileError: missing"),
    ]
    views, plants = build_tables(records, _manifest([("p1", "front"), ("p1", "side"), ("p2", "front")]), fuse="front")
    assert tuple(views.columns[: len(VIEW_COLUMNS)]) == VIEW_COLUMNS
    assert list(views.columns[-1:]) == ["split"]
    assert str(views["n_points"].dtype) == "Int64" and math.isnan(views["diameter_mm"].iloc[1])
    assert tuple(plants.columns[: len(PLANT_COLUMNS)]) == PLANT_COLUMNS
    assert list(plants.columns[-3:]) == ["n_views", "status", "error"]
    p1, p2 = plants.iloc[0], plants.iloc[1]
    assert (p1["status"], p1["n_views"], p1["diameter_mm"]) == ("partial", 1, 150.0)
    assert p1["error"].startswith("side view failed (CaptureError: bad depth)")
    assert math.isnan(p1["thickness_mm"])
    assert p2["status"] == "failed" and "front view failed" in p2["error"] and math.isnan(p2["diameter_mm"])


def test_view_measurement_from_dict_inverts_to_dict():
    ok = ViewMeasurement(
        plant_id="p1", view="side", diameter_mm=180.5, thickness_mm=31.25, n_points=1200, flags="axis_from_band",
        tilt_camera_deg=12.0, axis_source="band", radius_mm=90.1, fill_fraction=0.97, method="contour/planes",
        params={"erode_px": 2},
    )
    failed = ViewMeasurement(plant_id="p2", view="front", status="failed", error="too few points", n_points=12)
    for view in (ok, failed):
        assert ViewMeasurement.from_dict(view.to_dict()) == view
    assert ViewMeasurement.from_dict(ok.to_dict()).params == {}  # to_dict does not carry them


def test_view_measurement_from_dict_reads_a_failed_record():
    # the shard of a capture that could not be measured: JSON nulls take the field defaults
    view = ViewMeasurement.from_dict(failed_record("p3", "side", "CaptureError: 8-bit depth"))
    assert (view.status, view.error, view.n_points) == ("failed", "CaptureError: 8-bit depth", 0)
    assert math.isnan(view.diameter_mm) and math.isnan(view.thickness_mm) and view.flags == ""


def test_view_measurement_from_dict_rejects_unknown_keys():
    with pytest.raises(ValidationError, match="unknown key"):
        ViewMeasurement.from_dict({"plant_id": "p", "view": "front", "diameter": 1.0})
