"""sunkit.measure.side: rim thickness and diameter of analytic side views."""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_measure_helpers import side_head

import sunkit.measure.side as side_module
from sunkit.errors import ValidationError
from sunkit.measure import MeasureConfig, measure_view


def test_measure_view_side_cylinder_thickness_and_diameter():
    cap, masks = side_head()
    vm = measure_view(cap, masks, view="side")
    assert vm.status == "ok", vm.error
    assert vm.thickness_mm == pytest.approx(30.0, rel=0.04)
    assert vm.diameter_mm == pytest.approx(200.0, rel=0.04)
    assert vm.axis_source in ("disc", "band")


def test_measure_view_side_rotation_and_translation_invariant():
    t = [
        measure_view(*side_head(center=c, towards_deg=b, roll_deg=r), view="side").thickness_mm
        for c, b, r in (((0, 0, 900), 12, 0), ((80, 40, 950), 20, 10), ((-60, -30, 850), 6, -8))
    ]
    np.testing.assert_allclose(t, 30.0, rtol=0.05)


def test_measure_view_side_noise_robust():
    vm = measure_view(*side_head(noise=2.0, seed=4), view="side")
    assert vm.thickness_mm == pytest.approx(30.0, rel=0.08)


def test_measure_view_side_without_edge_fails_no_edge_visible():
    cap, masks = side_head()
    masks = masks.copy()
    masks[1] = False
    vm = measure_view(cap, masks, view="side")
    assert vm.status == "failed" and "not visible" in vm.error
    assert "no_edge_visible" in vm.flags


def test_measure_view_axis_search_subset_keeps_thickness():
    cap, masks = side_head(noise=0.5)
    full = measure_view(cap, masks, view="side", config=MeasureConfig(axis_search_points=0))
    sub = measure_view(cap, masks, view="side", config=MeasureConfig(axis_search_points=100))
    assert full.n_points > 300  # every 4th point or so enters the axis search
    assert sub.thickness_mm == pytest.approx(full.thickness_mm, rel=0.01)
    assert sub.diameter_mm == pytest.approx(full.diameter_mm, rel=0.01)
    with pytest.raises(ValidationError, match="axis_search_points"):
        MeasureConfig(axis_search_points=-1)


def test_measure_thickness_reports_points_on_both_boundary_planes(monkeypatch):
    cap, masks = side_head()
    vm = measure_view(cap, masks, view="side")
    assert vm.status == "ok" and "thickness_withheld_boundary_hidden" not in vm.flags
    # a clean band: both boundary curves are fully visible, each plane carries many outline points
    seen = []
    orig = side_module.measure_thickness

    def spy(*a, **k):
        res = orig(*a, **k)
        seen.append(res)
        return res

    monkeypatch.setattr(side_module, "measure_thickness", spy)
    measure_view(cap, masks, view="side")
    monkeypatch.undo()
    assert seen and seen[-1].method == "planes"
    assert min(seen[-1].n_upper, seen[-1].n_lower) >= 20
    # asking for more curve points than the outline has withholds the thickness, keeps the width
    need = max(seen[-1].n_upper, seen[-1].n_lower) + 1
    vm2 = measure_view(cap, masks, view="side", config=MeasureConfig(min_curve_points=need))
    assert vm2.status == "ok"
    assert math.isnan(vm2.thickness_mm)
    assert "thickness_withheld_boundary_hidden" in vm2.flags
    assert vm2.diameter_mm == pytest.approx(vm.diameter_mm)


def _scattered_disc_depth(share_lost: float = 0.6, seed: int = 3):
    """The side head with ``share_lost`` of its disc-surface pixels' depth gone at random, as a disc
    face seen at grazing incidence returns it."""
    cap, masks = side_head(towards_deg=35)
    depth = cap.depth.copy()
    rows, cols = np.nonzero(masks[0] & ~masks[1] & (depth > 0))
    drop = np.random.default_rng(seed).random(len(rows)) < share_lost
    depth[rows[drop], cols[drop]] = 0
    return type(cap)(cap.color, depth, cap.intrinsics, plant_id="t"), masks


def test_disc_axis_sparse_takes_the_normal_from_scattered_disc_depth():
    cap, masks = _scattered_disc_depth()
    plain = measure_view(cap, masks, view="side")  # the inlier test keeps no scattered pixel
    assert plain.axis_source == "band" and "axis_from_band" in plain.flags
    sparse = measure_view(cap, masks, view="side", config=MeasureConfig(disc_axis_sparse=True))
    assert sparse.status == "ok", sparse.error
    assert sparse.axis_source == "disc" and "disc_axis_sparse" in sparse.flags
    assert sparse.thickness_mm == pytest.approx(30.0, rel=0.05)
    full = measure_view(*side_head(towards_deg=35), view="side", config=MeasureConfig(disc_axis_sparse=True))
    assert "disc_axis_sparse" not in full.flags  # enough inliers: the usual disc normal


def test_disc_axis_sparse_needs_enough_scattered_points():
    cap, masks = _scattered_disc_depth(share_lost=0.999)
    vm = measure_view(cap, masks, view="side", config=MeasureConfig(disc_axis_sparse=True))
    assert "disc_axis_sparse" not in vm.flags and vm.axis_source == "band"


def test_label_masks_find_an_edge_on_band_axis_from_fewer_points():
    # a head seen exactly edge-on at 1.8 m: no disc face, 170 band points (between the label
    # defaults' 100 and the class defaults' 200)
    cap, masks = side_head(towards_deg=0, center=(0, 0, 1800))
    model = measure_view(cap, masks, view="side")
    assert model.axis_source == "band" and 100 <= model.n_points < 200
    assert math.isnan(model.thickness_mm) and "thickness_withheld_few_band_points" in model.flags
    labels = measure_view(cap, masks, view="side", config=MeasureConfig.for_masks("labels"))
    assert labels.status == "ok" and "thickness_withheld_few_band_points" not in labels.flags
    assert labels.thickness_mm == pytest.approx(30.0, rel=0.1)
    assert labels.diameter_mm == pytest.approx(model.diameter_mm)


def test_band_outline_under_a_leaf_is_left_out_when_asked():
    cap, masks = side_head()
    depth = cap.depth.copy()
    cols = np.nonzero(masks[1].any(0))[0]
    leaf = np.zeros_like(masks[1])
    leaf[:, cols.min(): cols.min() + (cols.max() - cols.min()) // 3] = True  # the band's left third
    depth[leaf] = 700  # a leaf 200 mm nearer than the head
    m = masks.copy()
    m[:, leaf] = False
    cap = type(cap)(cap.color, depth, cap.intrinsics, plant_id="t")
    on = measure_view(cap, m, view="side", config=MeasureConfig(exclude_hidden_band_outline=True))
    assert on.status == "ok" and "band_outline_hidden_dropped" in on.flags
    assert on.thickness_mm == pytest.approx(30.0, rel=0.05)
    off = measure_view(cap, m, view="side")
    assert "band_outline_hidden_dropped" not in off.flags
    clean = measure_view(*side_head(), view="side", config=MeasureConfig(exclude_hidden_band_outline=True))
    assert "band_outline_hidden_dropped" not in clean.flags
    assert clean.thickness_mm == measure_view(*side_head(), view="side").thickness_mm
    with pytest.raises(ValidationError, match="exclude_hidden_band_outline"):
        MeasureConfig(exclude_hidden_band_outline=1)
