"""sunkit.batch.edge_crops: a side view measured once per edge crop, the median thickness kept."""

import numpy as np
import pytest

from sunkit import measure
from sunkit.batch.edge_crops import measure_members
from sunkit.errors import MeasurementError
from sunkit.measure.results import ViewMeasurement


def _masks(n_edge_px: int) -> np.ndarray:
    """(2, 4, 8) masks whose disc edge has ``n_edge_px`` pixels: the stand-in measurement's key."""
    m = np.zeros((2, 4, 8), bool)
    m[0, 0, :4] = True
    m[1].reshape(-1)[:n_edge_px] = True
    return m


@pytest.fixture
def by_edge_pixels(monkeypatch):
    """measure_view stand-in: thickness = the edge pixels (mm); 0 pixels fails the view, 1 withholds
    the thickness, 99 raises."""
    def fake(capture, masks, *, view, config=None, polygons=None):
        n = int(masks[1].sum())
        if n == 0:
            return ViewMeasurement(plant_id="p", view=view, status="failed", error="no band")
        if n == 1:
            return ViewMeasurement(plant_id="p", view=view, diameter_mm=200.0, flags="thickness_withheld")
        if n == 30:
            raise MeasurementError("nothing to measure")
        return ViewMeasurement(plant_id="p", view=view, diameter_mm=200.0 + n, thickness_mm=float(n), flags="a")
    monkeypatch.setattr(measure, "measure_view", fake)


def test_without_variants_the_masks_own_measurement(by_edge_pixels):
    masks = _masks(7)
    got, used = measure_members(None, masks, {"n_heads": 1, "ambiguous": False}, view="side", config=None)
    assert got.thickness_mm == 7.0 and got.flags == "a" and used is masks
    assert measure_members(None, masks, None, view="side", config=None)[0].thickness_mm == 7.0


def test_the_member_of_median_thickness_is_kept_whole(by_edge_pixels):
    zoom, a, b = _masks(12), _masks(5), _masks(20)
    got, used = measure_members(None, zoom, {"edge_variants": [a, b]}, view="side", config=None)
    assert got.thickness_mm == 12.0 and got.diameter_mm == 212.0 and got.flags == "a;edge_crops_median"
    assert used is zoom
    got, used = measure_members(None, a, {"edge_variants": [zoom, b]}, view="side", config=None)
    assert got.thickness_mm == 12.0 and used is zoom  # the median, whichever crop gave it


def test_a_majority_with_a_thickness_is_needed(by_edge_pixels):
    # two of three give one (the zoom crop failed): the lower of the two middle values
    got, used = measure_members(None, _masks(0), {"edge_variants": [_masks(9), _masks(14)]}, view="side", config=None)
    assert got.thickness_mm == 9.0 and "edge_crops_median" in got.flags
    # one of three: the zoom crop's own measurement, as measured
    got, used = measure_members(None, _masks(1), {"edge_variants": [_masks(0), _masks(14)]}, view="side", config=None)
    assert np.isnan(got.thickness_mm) and got.flags == "thickness_withheld" and int(used[1].sum()) == 1
    # the zoom crop raises and no majority: its error, as without variants
    with pytest.raises(MeasurementError, match="nothing to measure"):
        measure_members(None, _masks(30), {"edge_variants": [_masks(0), _masks(14)]}, view="side", config=None)
    got, _ = measure_members(None, _masks(30), {"edge_variants": [_masks(8), _masks(14)]}, view="side", config=None)
    assert got.thickness_mm == 8.0


def test_the_median_is_flagged_by_the_kind_of_variant(by_edge_pixels):
    heads = {"edge_variants": [_masks(5), _masks(20)], "variants_flag": "zoom_crops_median"}
    got, _ = measure_members(None, _masks(12), heads, view="side", config=None)
    assert got.thickness_mm == 12.0 and got.flags == "a;zoom_crops_median"
