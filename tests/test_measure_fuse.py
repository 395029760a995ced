"""sunkit.measure.fuse: a plant's views fused into one measurement."""

from __future__ import annotations

import math

import pytest

from sunkit.errors import ValidationError
from sunkit.measure import ViewMeasurement, fuse_plant


def test_fuse_plant_mean_max_and_disagreement():
    f = ViewMeasurement("p1", "front", diameter_mm=200.0)
    s = ViewMeasurement("p1", "side", diameter_mm=196.0, thickness_mm=30.0, flags="axis_from_band")
    pm = fuse_plant([f, s], fuse="mean")
    assert pm.diameter_mm == pytest.approx(198.0) and pm.thickness_mm == 30.0
    assert pm.view_diff_mm == pytest.approx(-4.0) and pm.view_diff_pct == pytest.approx(-2.0)
    assert pm.flags == "side:axis_from_band"
    assert fuse_plant([f, s], fuse="max").diameter_mm == 200.0


def test_fuse_plant_front_uses_side_when_front_outline_hidden():
    f = ViewMeasurement("p1", "front", diameter_mm=200.0)
    s = ViewMeasurement("p1", "side", diameter_mm=196.0, thickness_mm=30.0)
    assert fuse_plant([f, s], fuse="front").diameter_mm == 200.0
    hidden = ViewMeasurement("p1", "front", diameter_mm=120.0)
    pm = fuse_plant([hidden, s], fuse="front", disagree_rule="larger")  # side > 1.15 x front: taken as hidden
    assert pm.diameter_mm == 196.0 and "front_outline_occluded" in pm.flags
    short_arc = ViewMeasurement("p1", "front", diameter_mm=120.0, outline_visible_arc=0.3)
    pm = fuse_plant([short_arc, s], fuse="front")  # the default rule: hidden when its visible arc is short
    assert pm.diameter_mm == 196.0 and "front_outline_occluded" in pm.flags
    pm = fuse_plant([hidden, s], fuse="front", disagree_rule="front")  # a visible front keeps its value, flagged
    assert pm.diameter_mm == 120.0 and "views_disagree" in pm.flags


def test_fuse_plant_ignores_failed_views():
    f = ViewMeasurement("p1", "front", status="failed", error="empty")
    s = ViewMeasurement("p1", "side", diameter_mm=196.0, thickness_mm=30.0)
    pm = fuse_plant([f, s])
    assert pm.diameter_mm == 196.0 and math.isnan(pm.diameter_front_mm) and pm.n_views == 1
    assert math.isnan(fuse_plant([], plant_id="x").diameter_mm)


def test_fuse_plant_rejects_bad_fuse():
    with pytest.raises(ValidationError, match="fuse"):
        fuse_plant([], fuse="median")


def test_fuse_plant_withholds_a_close_call_that_no_second_view_confirms():
    close = ViewMeasurement("p1", "front", diameter_mm=288.0, flags="target_ambiguous")
    failed_side = ViewMeasurement("p1", "side", status="failed", error="no disc_edge pixels")
    assert fuse_plant([close, failed_side]).diameter_mm == 288.0  # off by default
    pm = fuse_plant([close, failed_side], withhold_ambiguous=True)
    assert math.isnan(pm.diameter_mm) and math.isnan(pm.diameter_u_mm)
    assert (pm.diameter_source, pm.diameter_reason) == ("none", "only_view_ambiguous")
    assert pm.diameter_front_mm == 288.0 and "front:target_ambiguous" in pm.flags  # the view's value stays
    side_only = ViewMeasurement("p1", "side", diameter_mm=150.0, thickness_mm=30.0, flags="target_ambiguous")
    pm = fuse_plant([side_only], withhold_ambiguous=True)
    assert math.isnan(pm.diameter_mm) and pm.thickness_mm == 30.0  # only the diameter is withheld
    # a second view confirms or not: the two-view rules decide, as without the setting
    side = ViewMeasurement("p1", "side", diameter_mm=280.0, thickness_mm=30.0)
    assert fuse_plant([close, side], withhold_ambiguous=True).diameter_mm == fuse_plant([close, side]).diameter_mm
    clear = ViewMeasurement("p1", "front", diameter_mm=200.0)
    assert fuse_plant([clear, failed_side], withhold_ambiguous=True).diameter_mm == 200.0


def test_fuse_plant_withholds_the_thickness_of_a_side_view_larger_than_its_front():
    front = ViewMeasurement("p1", "front", diameter_mm=200.0, diameter_u_mm=2.0)
    wide = ViewMeasurement("p1", "side", diameter_mm=280.0, diameter_u_mm=5.0, thickness_mm=45.0, thickness_u_mm=3.0)
    pm = fuse_plant([front, wide], fuse="front")
    assert pm.thickness_mm == 45.0 and "views_disagree" in pm.flags  # off by default
    pm = fuse_plant([front, wide], fuse="front", withhold_larger_side=True)
    assert math.isnan(pm.thickness_mm) and math.isnan(pm.thickness_u_mm)
    assert pm.flags.split(";") == ["views_disagree", "thickness_withheld_side_larger"]
    assert (pm.diameter_mm, pm.diameter_source) == (200.0, "front")  # the diameter as without the setting
    # a smaller side view (occlusion only shrinks a width), views that agree, and a side value taken keep it
    narrow = ViewMeasurement("p1", "side", diameter_mm=150.0, diameter_u_mm=5.0, thickness_mm=30.0)
    assert fuse_plant([front, narrow], fuse="front", withhold_larger_side=True).thickness_mm == 30.0
    close = ViewMeasurement("p1", "side", diameter_mm=205.0, diameter_u_mm=5.0, thickness_mm=31.0)
    assert fuse_plant([front, close], fuse="front", withhold_larger_side=True).thickness_mm == 31.0
    hidden = ViewMeasurement("p1", "front", diameter_mm=200.0, diameter_u_mm=2.0, outline_visible_arc=0.3)
    pm = fuse_plant([hidden, wide], fuse="front", withhold_larger_side=True)
    assert pm.diameter_source == "side" and pm.thickness_mm == 45.0


def test_fuse_plant_withholds_the_thickness_of_two_views_more_than_half_apart():
    front = ViewMeasurement("p1", "front", diameter_mm=200.0, diameter_u_mm=2.0)
    far = ViewMeasurement("p1", "side", diameter_mm=90.0, diameter_u_mm=5.0, thickness_mm=20.0, thickness_u_mm=3.0)
    assert fuse_plant([front, far], fuse="front", withhold_far_apart=None).thickness_mm == 20.0  # None: kept
    pm = fuse_plant([front, far], fuse="front")  # 110 mm apart, more than the default half of 200
    assert math.isnan(pm.thickness_mm) and math.isnan(pm.thickness_u_mm)
    assert pm.flags.split(";") == ["views_disagree", "thickness_withheld_views_far_apart"]
    assert (pm.diameter_mm, pm.diameter_source) == (200.0, "front")  # the diameter as without the setting
    # either way round: a side view far larger too; views that disagree by less keep it
    wide = ViewMeasurement("p1", "side", diameter_mm=310.0, diameter_u_mm=5.0, thickness_mm=45.0)
    assert math.isnan(fuse_plant([front, wide], fuse="front", withhold_far_apart=0.5).thickness_mm)
    apart = ViewMeasurement("p1", "side", diameter_mm=140.0, diameter_u_mm=5.0, thickness_mm=30.0)
    pm = fuse_plant([front, apart], fuse="front", withhold_far_apart=0.5)
    assert pm.thickness_mm == 30.0 and "views_disagree" in pm.flags
    with pytest.raises(ValidationError, match="withhold_far_apart"):
        fuse_plant([front, far], withhold_far_apart=0.0)
