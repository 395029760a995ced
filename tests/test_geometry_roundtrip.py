"""Measured geometry as data: what a view fitted, serialised per capture and read back exactly."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from test_measure_helpers import front_head, side_head

from sunkit.batch import run_measure
from sunkit.batch.capture import read_view_geometry
from sunkit.batch.shards import GEOMETRY_DIR
from sunkit.errors import ValidationError
from sunkit.measure import ViewMeasurement, measure_view
from sunkit.measure.geometry import GEOMETRY_SCHEMA, MeasuredGeometry

sys.path.insert(0, str(Path(__file__).parent))
import batch_helpers as bh  # noqa: E402
from batch_helpers import clean_run, dataset  # noqa: E402, F401  (fixtures)


@pytest.fixture(scope="module")
def front_view() -> ViewMeasurement:
    return measure_view(*front_head(r=100.0), view="front")


@pytest.fixture(scope="module")
def side_view() -> ViewMeasurement:
    return measure_view(*side_head(t=30.0), view="side")


def _same(a: MeasuredGeometry, b: MeasuredGeometry) -> None:
    assert a.to_dict() == b.to_dict()
    assert np.array_equal(a.outline_mm, b.outline_mm) and np.array_equal(a.on_model, b.on_model)


def test_front_geometry_round_trips_through_json(front_view):
    g = front_view.geometry
    back = MeasuredGeometry.from_dict(json.loads(json.dumps(g.to_dict())))
    _same(g, back)
    assert back.ellipse.major_mm == pytest.approx(front_view.ellipse_major_mm)
    assert np.array_equal(back.ellipse.centre_mm, g.ellipse.centre_mm)


def test_side_geometry_round_trips_through_json(side_view):
    g = side_view.geometry
    _same(g, MeasuredGeometry.from_dict(json.loads(json.dumps(g.to_dict()))))


def test_view_measurement_to_json_round_trips_with_its_geometry(side_view):
    text = json.dumps(side_view.to_json())
    back = ViewMeasurement.from_dict(json.loads(text))
    assert json.dumps(back.to_json()) == text  # NaN-aware: NaN == NaN as text
    _same(back.geometry, side_view.geometry)
    assert "geometry" not in side_view.to_dict()  # the table row stays as it was


def test_front_geometry_is_the_fitted_disc(front_view):
    g = front_view.geometry
    assert g.view == "front" and len(g.outline_mm) == len(g.on_model) > 50
    assert g.ellipse.major_mm == pytest.approx(200.0, abs=2.0)
    # the disc faces the camera: its axis is the optical axis (towards the camera), the centre on it
    assert g.head_axis @ np.array([0.0, 0.0, -1.0]) == pytest.approx(1.0, abs=1e-3)
    assert np.allclose(g.ellipse.centre_mm, [0.0, 0.0, 600.0], atol=1.0)
    # the outline points lie on the fitted ellipse's plane and at its radius
    d = g.outline_mm - g.ellipse.centre_mm
    assert np.abs(d @ g.ellipse.normal).max() < 1.0
    assert np.median(np.linalg.norm(d, axis=1)) == pytest.approx(100.0, abs=1.5)
    assert g.on_model_fraction > 0.9 and g.outline_hidden_fraction == 0.0


def test_side_geometry_planes_are_the_thickness_apart(side_view):
    g = side_view.geometry
    assert g.view == "side" and g.band is not None and g.ellipse is None
    gap = float(g.front_plane.signed_distance(g.back_plane.point_mm)[0])
    assert -gap == pytest.approx(side_view.thickness_mm, abs=1e-6)
    assert abs(float(g.head_axis @ g.front_plane.normal)) == pytest.approx(1.0)
    assert g.band.radius_mm == pytest.approx(100.0, rel=0.05)
    on = g.outline_mm[g.on_model]
    near = np.minimum(np.abs(g.front_plane.signed_distance(on)), np.abs(g.back_plane.signed_distance(on)))
    assert len(on) > 20 and near.max() < 10.0


def test_failed_view_has_no_geometry():
    cap, masks = front_head()
    masks[:] = False
    view = measure_view(cap, masks, view="front")
    assert view.status == "failed" and view.geometry is None
    assert ViewMeasurement.from_dict(view.to_json()).geometry is None


def test_geometry_from_dict_rejects_another_schema_and_unknown_keys(front_view):
    d = front_view.geometry.to_dict()
    with pytest.raises(ValidationError, match="schema"):
        MeasuredGeometry.from_dict({**d, "schema": GEOMETRY_SCHEMA + 1})
    with pytest.raises(ValidationError, match="unknown key"):
        MeasuredGeometry.from_dict({**d, "spline": []})
    with pytest.raises(ValidationError, match="on_model"):
        MeasuredGeometry(view="front", outline_mm=np.zeros((3, 3)), on_model=np.zeros(2, bool))


def test_run_writes_one_geometry_file_per_measured_capture(clean_run):  # noqa: F811
    views = pd.read_csv(clean_run / "views.csv", dtype={"plant_id": str})
    files = sorted((clean_run / GEOMETRY_DIR).glob("*.json"), key=lambda p: int(p.stem))
    assert [int(p.stem) for p in files] == list(range(1, len(views) + 1))
    for path, row in zip(files, views.itertuples(), strict=True):
        view = read_view_geometry(path)
        assert (view.plant_id, view.view) == (row.plant_id, row.view)
        assert view.diameter_mm == pytest.approx(row.diameter_mm, abs=0.005)
        assert view.geometry is not None and view.geometry.view == row.view


def test_rerun_and_resume_write_the_same_geometry_bytes_and_drop_stale_files(clean_run, dataset, tmp_path):  # noqa: F811
    run_measure(dataset, tmp_path, masks="labels", progress=False)
    (tmp_path / GEOMETRY_DIR / "99.json").write_text("{}")
    run_measure(dataset, tmp_path, masks="labels", progress=False, resume=True)
    names = sorted(p.name for p in (tmp_path / GEOMETRY_DIR).glob("*.json"))
    assert names == sorted(p.name for p in (clean_run / GEOMETRY_DIR).glob("*.json"))
    for name in names:
        assert (tmp_path / GEOMETRY_DIR / name).read_bytes() == (clean_run / GEOMETRY_DIR / name).read_bytes()
    assert bh.table_bytes(tmp_path) == bh.table_bytes(clean_run)


def test_read_view_geometry_rejects_a_file_that_is_not_one(tmp_path):
    path = tmp_path / "1.json"
    path.write_text(json.dumps({"row": 1}))
    with pytest.raises(ValidationError, match="record"):
        read_view_geometry(path)
