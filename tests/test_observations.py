"""observations.csv (long format) and the rounding of every table's floats to their meaning."""

from __future__ import annotations

import io
import math
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from sunkit.batch import format_table
from sunkit.batch.capture import failed_record
from sunkit.batch.observations import OBSERVATION_COLUMNS, OUTPUT_FILES, observations_table, write_tables
from sunkit.batch.tables import build_tables, column_unit, round_to_unit
from sunkit.measure import ViewMeasurement

sys.path.insert(0, str(Path(__file__).parent))
from batch_helpers import clean_run, dataset  # noqa: E402, F401  (fixtures)


def _manifest(rows):
    n = len(rows)
    return pd.DataFrame({
        "row": range(1, 1 + n), "plant_id": [p for p, _ in rows], "view": [v for _, v in rows],
        "color": ["c"] * n, "depth": ["d"] * n, "intrinsics": ["i"] * n, "labels": ["l"] * n,
        "row_error": [""] * n, "split": ["test"] * n,
    })


@pytest.fixture()
def tables():
    records = [
        ViewMeasurement(plant_id="p1", view="front", diameter_mm=150.123456, diameter_u_mm=0.314159,
                        tilt_camera_deg=12.345678, tilt_horizontal_deg=-3.21, n_points=900, method="m-front",
                        fill_fraction=0.987654).to_dict(),
        ViewMeasurement(plant_id="p1", view="side", diameter_mm=147.0, diameter_u_mm=5.9, thickness_mm=30.456,
                        thickness_u_mm=1.234, tilt_camera_deg=80.0, tilt_horizontal_deg=10.0, n_points=500,
                        flags="axis_from_band", method="m-side").to_dict(),
        failed_record("p2", "front", "CaptureError: bad depth"),
        ViewMeasurement(plant_id="p2", view="side", diameter_mm=160.0, diameter_u_mm=6.4, n_points=300,
                        flags="thickness_withheld_boundary_hidden", method="m-side").to_dict(),
    ]
    manifest = _manifest([("p1", "front"), ("p1", "side"), ("p2", "front"), ("p2", "side")])
    return build_tables(records, manifest, fuse="front")


def test_observations_table_has_view_and_fused_rows_of_measured_numbers(tables):
    obs = observations_table(*tables)
    assert tuple(obs.columns) == OBSERVATION_COLUMNS
    got = list(zip(obs["plant_id"], obs["view"], obs["trait"], strict=True))
    assert got == [
        ("p1", "front", "diameter"), ("p1", "front", "tilt_camera"), ("p1", "front", "tilt_horizontal"),
        ("p1", "side", "diameter"), ("p1", "side", "thickness"), ("p1", "side", "tilt_camera"),
        ("p1", "side", "tilt_horizontal"), ("p1", "fused", "diameter"), ("p1", "fused", "thickness"),
        # p2: the front view failed, the side's thickness was withheld: no rows for them
        ("p2", "side", "diameter"), ("p2", "fused", "diameter"),
    ]
    p1 = obs[obs["plant_id"] == "p1"].set_index(["view", "trait"])
    assert p1.loc[("front", "diameter"), "uncertainty"] == pytest.approx(0.314159)
    assert math.isnan(p1.loc[("front", "tilt_camera"), "uncertainty"])
    assert p1.loc[("fused", "diameter"), "method"] == "fuse=front"
    assert p1.loc[("side", "thickness"), "flags"] == "axis_from_band"
    assert p1.loc[("front", "tilt_camera"), "unit"] == "deg" and p1.loc[("side", "diameter"), "unit"] == "mm"
    assert obs["frame"].tolist()[:3] == [1, 1, 1] and obs["frame"].isna().sum() == 3  # fused rows


def test_observations_frame_is_the_manifests_frame_number_when_given(tables):
    views, plants = tables
    views = views.assign(frame=["17", "", "", "3"])  # a manifest column (text), e.g. from a recording
    obs = observations_table(views, plants)
    by_view = obs[obs["view"] != "fused"].groupby(["plant_id", "view"])["frame"].first()
    assert by_view.to_dict() == {("p1", "front"): 17, ("p1", "side"): 1, ("p2", "side"): 3}


def test_observations_csv_rounds_values_by_their_unit(tables):
    text = format_table(observations_table(*tables))
    back = pd.read_csv(io.StringIO(text), dtype=str, keep_default_na=False)
    row = back[(back["view"] == "front") & (back["trait"] == "diameter")].iloc[0]
    assert (row["value"], row["uncertainty"], row["frame"]) == ("150.12", "0.31", "1")
    tilt = back[(back["view"] == "front") & (back["trait"] == "tilt_camera")].iloc[0]
    assert (tilt["value"], tilt["uncertainty"]) == ("12.35", "")
    assert (back[back["view"] == "fused"]["frame"] == "").all()


def test_views_and_plants_floats_are_rounded_to_their_meaning(tables):
    views, plants = tables
    v = pd.read_csv(io.StringIO(format_table(views)), dtype=str, keep_default_na=False).iloc[0]
    assert (v["diameter_mm"], v["diameter_u_mm"], v["tilt_camera_deg"], v["fill_fraction"]) == (
        "150.12", "0.31", "12.35", "0.9877")
    p = pd.read_csv(io.StringIO(format_table(plants)), dtype=str, keep_default_na=False).iloc[0]
    assert (p["diameter_mm"], p["thickness_u_mm"], p["view_diff_mm"], p["view_diff_pct"]) == (
        "150.12", "1.23", "-3.12", "-2.08")


def test_round_to_unit_and_column_unit():
    assert [column_unit(n) for n in ("diameter_u_mm", "tilt_camera_deg", "view_diff_pct", "fill_fraction")] == [
        "mm", "deg", "%", "1"]
    assert round_to_unit(1.005e3, "mm") == 1005.0 and round_to_unit(-0.004, "mm") == 0.0
    assert math.copysign(1.0, round_to_unit(-0.004, "mm")) == 1.0  # no "-0"
    assert round_to_unit(123456.7, "1") == 123500.0 and round_to_unit(0.000123456, "1") == 0.0001235
    assert math.isnan(round_to_unit(float("nan"), "mm"))


def test_write_tables_writes_the_three_tables(tables, tmp_path):
    obs = write_tables(tmp_path, *tables)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(OUTPUT_FILES)
    assert (tmp_path / "observations.csv").read_text() == format_table(obs)
    assert (tmp_path / "plants.csv").read_text() == format_table(tables[1])


def test_observations_of_a_run_carry_the_runs_numbers(clean_run):  # noqa: F811
    views = pd.read_csv(clean_run / "views.csv", dtype={"plant_id": str})
    plants = pd.read_csv(clean_run / "plants.csv", dtype={"plant_id": str})
    obs = observations_table(views, plants)
    fused = obs[(obs["view"] == "fused") & (obs["trait"] == "thickness")].set_index("plant_id")
    assert np.allclose(fused["value"], plants.set_index("plant_id").loc[fused.index, "thickness_mm"])
    assert np.allclose(fused["uncertainty"], plants.set_index("plant_id").loc[fused.index, "thickness_u_mm"])
    assert (obs["uncertainty"][obs["unit"] == "mm"] > 0).all()
    # the run's bytes are the formatted table of what it read back: rounding is idempotent
    assert format_table(observations_table(views, plants)) == format_table(obs)
