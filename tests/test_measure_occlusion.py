"""Measuring through occlusion: hidden outline left out of the fit, touching neighbours split by depth,
and a fusion that says why it took a view."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from test_measure_helpers import front_head, occluded_front

from sunkit.errors import ValidationError
from sunkit.io import Capture
from sunkit.measure import MeasureConfig, ViewMeasurement, fuse_plant, measure_view
from sunkit.measure.outline import outline_occlusion, outline_occlusion_points, region_boundary_px


def _leaf(share: float, leaf_depth: int = 400):
    """The 200 mm front disc at 600 mm with a nearer half-plane leaf over ``share`` of its outline (by angle)."""
    cap, masks = front_head()
    depth = cap.depth.copy()
    depth[depth == 0] = 1500  # a background behind the head
    ys, xs = np.nonzero(masks[0])
    cx, cy, r = xs.mean(), ys.mean(), np.sqrt(len(xs) / np.pi)
    u, v = np.meshgrid(np.arange(depth.shape[1]), np.arange(depth.shape[0]))
    n = np.array([np.cos(0.7), np.sin(0.7)])
    leaf = (u - cx) * n[0] + (v - cy) * n[1] > r * np.cos(np.pi * share)
    depth[leaf] = leaf_depth
    masks = masks.copy()
    masks[:, leaf] = False
    return Capture(cap.color, depth, cap.intrinsics, plant_id="t", view=None), masks


def test_outline_occlusion_points_marks_the_points_beside_the_leaf():
    cap, masks = occluded_front(400)
    uv = region_boundary_px(masks[0])
    hidden, unknown = outline_occlusion_points(cap.depth.astype(float), masks[0], uv, np.full(len(uv), 600.0),
                                               margin_mm=30.0)
    assert hidden.shape == unknown.shape == (len(uv),) and not (hidden & unknown).any()
    cut = uv[:, 0].min() + 0.3 * np.ptp(uv[:, 0])  # the leaf covers the left 30 % of the disc
    assert hidden[uv[:, 0] > cut + 3].sum() == 0 and hidden[uv[:, 0] < cut - 1].mean() > 0.6
    frac = outline_occlusion(cap.depth.astype(float), masks[0], uv, np.full(len(uv), 600.0), margin_mm=30.0)
    assert frac == (pytest.approx(hidden.mean()), pytest.approx(unknown.mean()))


@pytest.mark.parametrize("share", [0.3, 0.45])
def test_front_diameter_through_a_leaf_stays_true(share):
    cap, masks = _leaf(share)
    vm = measure_view(cap, masks, view="front")
    assert vm.ok and "outline_occluded" in vm.flags.split(";")
    assert vm.diameter_mm == pytest.approx(200.0, rel=0.01)
    assert vm.outline_visible_arc == pytest.approx(1.0 - share, abs=0.06)
    assert 0.15 < vm.outline_hidden_fraction < 0.5
    budget = vm.geometry.budgets["diameter"]
    assert budget["hidden_mm"] == pytest.approx(0.03 * vm.diameter_mm * (1 - vm.outline_visible_arc)
                                                / vm.outline_visible_arc)
    assert abs(vm.diameter_mm - 200.0) <= 2 * vm.diameter_u_mm
    # with the hidden arc in the fit, the leaf's edge draws the ellipse in
    old = measure_view(cap, masks, view="front", config=MeasureConfig(exclude_hidden_outline=False))
    assert abs(old.diameter_mm - 200.0) > 4.0
    assert "hidden_mm" not in old.geometry.budgets["diameter"]


def test_front_view_with_most_of_its_outline_hidden_fails_with_its_reason():
    cap, masks = _leaf(0.72)
    vm = measure_view(cap, masks, view="front")
    assert not vm.ok and "outline_mostly_hidden" in vm.flags.split(";")
    assert "of the disc outline is visible" in vm.error and "min_visible_outline" in vm.error
    # a circle through the visible arc when asked for one below a visible share
    cap, masks = _leaf(0.45)
    vm = measure_view(cap, masks, view="front", config=MeasureConfig(ellipse_min_visible=0.7))
    assert vm.ok and "outline_circle_fit" in vm.flags.split(";")
    assert vm.diameter_mm == pytest.approx(vm.circle_diameter_mm) == pytest.approx(200.0, rel=0.01)


def _neighbour(depth_units: int, dx: int = 75, r_px: int = 32):
    """The front disc (radius 50 px at 600 mm) with a neighbour's disc of ``r_px`` touching it, at another depth."""
    cap, masks = front_head()
    h, w = cap.depth.shape
    v, u = np.mgrid[0:h, 0:w]
    blob = (u - ((w - 1) / 2 + dx)) ** 2 + (v - (h - 1) / 2) ** 2 <= r_px**2
    depth = cap.depth.copy()
    near = depth_units < 600
    put = blob if near else blob & ~masks[0]  # a farther neighbour is hidden by the disc
    depth[put] = depth_units
    m = masks.copy()
    m[0] |= put
    if near:
        m[1] &= ~put
    return Capture(cap.color, depth, cap.intrinsics, plant_id="t"), m, put.sum() / m[0].sum()


@pytest.mark.parametrize("depth_units", [450, 800])
def test_touching_neighbour_at_another_depth_is_split_off(depth_units):
    cap, masks, share = _neighbour(depth_units)
    assert 0.1 < share < 0.4
    vm = measure_view(cap, masks, view="front")
    assert vm.ok and "mask_depth_split" in vm.flags.split(";")
    assert vm.mask_split_fraction == pytest.approx(share, abs=0.02)
    assert vm.diameter_mm == pytest.approx(200.0, rel=0.015)
    # a nearer neighbour hides the disc's outline where they touch; a farther one does not
    assert (vm.outline_hidden_fraction > 0.05) == (depth_units < 600)
    merged = measure_view(cap, masks, view="front", config=MeasureConfig(depth_split_margin_mm=0.0))
    assert "mask_depth_split" not in merged.flags.split(";")
    assert merged.diameter_mm > 215.0 or not merged.ok


def _petal_lobes(cap, masks):
    """``cap``/``masks`` with three petal lobes at the disc's own depth running out of its lower edge
    (10 px long: the mask went on into the head's petals)."""
    h, w = masks.shape[1:]
    v, u = np.mgrid[0:h, 0:w]
    cy, cx = (h - 1) / 2, (w - 1) / 2
    lobes = np.zeros((h, w), dtype=bool)
    for ang in np.radians([-120.0, -90.0, -60.0]):  # image y down: the lower edge
        px, py = cx + 55 * np.cos(ang), cy - 55 * np.sin(ang)
        lobes |= ((u - px) ** 2 + (v - py) ** 2 <= 6**2)
    lobes &= ~masks[0]
    depth = cap.depth.copy()
    depth[lobes] = int(np.median(cap.depth[masks[0]]))
    m = masks.copy()
    m[0] |= lobes
    return Capture(cap.color, depth, cap.intrinsics, plant_id="t"), m


def test_consensus_ellipse_of_a_split_front_leaves_the_heads_own_petals_out():
    cap, masks = _petal_lobes(*_neighbour(800)[:2])
    plain = measure_view(cap, masks, view="front")
    assert plain.ok and "mask_depth_split" in plain.flags.split(";")
    assert plain.diameter_mm > 206.0  # the lobes, at the disc's depth, survive the split
    cons = measure_view(cap, masks, view="front", config=MeasureConfig(ellipse_consensus_px=1.5))
    assert cons.ok and cons.diameter_mm == pytest.approx(200.0, rel=0.015)
    # without a split the setting changes nothing
    cap2, masks2 = _petal_lobes(*front_head())
    a = measure_view(cap2, masks2, view="front")
    b = measure_view(cap2, masks2, view="front", config=MeasureConfig(ellipse_consensus_px=1.5))
    assert "mask_depth_split" not in a.flags.split(";") and b.diameter_mm == a.diameter_mm


def test_a_clean_disc_is_not_split():
    vm = measure_view(*front_head(noise=1.0), view="front")
    assert vm.ok and "mask_depth_split" not in vm.flags.split(";") and vm.mask_split_fraction == 0.0
    assert vm.outline_hidden_fraction == 0.0 and vm.outline_visible_arc == 1.0


def test_occlusion_settings_are_validated():
    for bad in (dict(min_visible_outline=1.5), dict(ellipse_min_visible=-0.1), dict(depth_split_margin_mm=-1.0),
                dict(depth_split_jump_mm=0.0), dict(depth_split_min_share=2.0), dict(exclude_hidden_outline="yes"),
                dict(u_hidden_outline=-0.01)):
        with pytest.raises(ValidationError, match=next(iter(bad))):
            MeasureConfig(**bad)


def _views(d_front, u_front, d_side, u_side, arc=1.0):
    front = ViewMeasurement("p", "front", diameter_mm=d_front, diameter_u_mm=u_front, outline_visible_arc=arc)
    side = ViewMeasurement("p", "side", diameter_mm=d_side, diameter_u_mm=u_side, thickness_mm=30.0,
                           thickness_u_mm=1.0)
    return [front, side]


def test_fuse_flags_views_that_disagree_and_takes_the_larger():
    pm = fuse_plant(_views(300.0, 1.0, 200.0, 8.0), fuse="front")  # a front 50 % above its side view
    assert "views_disagree" in pm.flags.split(";")
    assert pm.diameter_mm == 300.0 and (pm.diameter_source, pm.diameter_reason) == ("front", "views_disagree")
    assert pm.diameter_u_mm > 40.0  # the disagreement is in the u
    pm = fuse_plant(_views(200.0, 1.0, 235.0, 2.0), fuse="front",  # side 17.5 % above: the front is hidden
                    disagree_rule="larger")
    assert {"views_disagree", "front_outline_occluded"} <= set(pm.flags.split(";")) and pm.diameter_mm == 235.0
    assert pm.diameter_source == "side"
    # within the floor (a side view reads a little low) or within the combined u: no flag
    for views in (_views(200.0, 0.3, 185.0, 0.5), _views(200.0, 10.0, 170.0, 10.0)):
        pm = fuse_plant(views, fuse="front")
        assert "views_disagree" not in pm.flags and pm.diameter_mm == 200.0 and pm.diameter_reason == "fuse_front"
    with pytest.raises(ValidationError, match="disagree_k"):
        fuse_plant(_views(200.0, 1.0, 190.0, 1.0), disagree_k=0.0)


def test_fuse_disagree_rule_front_keeps_a_visible_front_against_a_larger_side_view():
    # field scenes: a neighbour merged into the side view's band inflates it
    for d_side in (235.0, 320.0):
        pm = fuse_plant(_views(200.0, 1.0, d_side, 2.0), fuse="front", disagree_rule="front")
        assert pm.diameter_mm == 200.0 and (pm.diameter_source, pm.diameter_reason) == ("front", "views_disagree")
        assert "views_disagree" in pm.flags.split(";") and "front_outline_occluded" not in pm.flags
        assert pm.diameter_u_mm > 10.0  # the disagreement stays in the u
    # a front whose outline is mostly hidden still gives way to the side view
    pm = fuse_plant(_views(185.0, 3.0, 240.0, 8.0, arc=0.45), fuse="front", disagree_rule="front")
    assert pm.diameter_mm == 240.0 and pm.diameter_reason == "front_outline_hidden"
    # views that agree fuse as before; with "mean" a disagreement keeps the front too
    assert fuse_plant(_views(200.0, 0.3, 185.0, 0.5), fuse="front", disagree_rule="front").diameter_mm == 200.0
    assert fuse_plant(_views(200.0, 1.0, 300.0, 1.0), fuse="mean", disagree_rule="front").diameter_mm == 200.0
    with pytest.raises(ValidationError, match="disagree_rule"):
        fuse_plant(_views(200.0, 1.0, 190.0, 1.0), disagree_rule="smaller")
    # front_unless_occluded: the larger side wins only against a front flagged outline_occluded
    views = _views(200.0, 1.0, 235.0, 2.0)
    assert fuse_plant(views, fuse="front", disagree_rule="front_unless_occluded").diameter_mm == 200.0
    views[0] = replace(views[0], flags="outline_occluded")
    assert fuse_plant(views, fuse="front", disagree_rule="front_unless_occluded").diameter_mm == 235.0


def test_fuse_default_keeps_a_round_front_and_gives_way_to_a_larger_side_when_the_front_is_elongated():
    round_front = _views(200.0, 1.0, 260.0, 2.0)
    round_front[0] = replace(round_front[0], ellipse_major_mm=201.0, ellipse_minor_mm=193.0)
    pm = fuse_plant(round_front, fuse="front")  # a whole disc: the side view took a neighbour
    assert pm.diameter_mm == 200.0 and pm.diameter_reason == "views_disagree"
    partial = [replace(round_front[0], ellipse_minor_mm=110.0), round_front[1]]  # ratio 0.55: part of an outline
    pm = fuse_plant(partial, fuse="front")
    assert pm.diameter_mm == 260.0 and pm.diameter_source == "side" and "front_outline_occluded" in pm.flags
    assert fuse_plant(partial, fuse="front", min_front_axis_ratio=0.5).diameter_mm == 200.0
    with pytest.raises(ValidationError, match="min_front_axis_ratio"):
        fuse_plant(partial, min_front_axis_ratio=0.0)


def test_fuse_leans_on_the_side_view_when_the_front_outline_is_mostly_hidden():
    pm = fuse_plant(_views(185.0, 3.0, 192.0, 8.0, arc=0.45), fuse="front")
    assert pm.diameter_mm == 192.0 and (pm.diameter_source, pm.diameter_reason) == ("side", "front_outline_hidden")
    assert "front_outline_occluded" in pm.flags.split(";")
    pm = fuse_plant(_views(185.0, 3.0, 192.0, 8.0, arc=0.45), fuse="mean")
    assert pm.diameter_mm == 192.0 and pm.diameter_reason == "front_outline_hidden"
    pm = fuse_plant(_views(185.0, 3.0, 192.0, 8.0, arc=0.7), fuse="front")
    assert pm.diameter_mm == 185.0 and pm.diameter_reason == "fuse_front" and pm.flags == ""
    only = fuse_plant(_views(185.0, 3.0, 192.0, 8.0, arc=0.45)[:1], fuse="front")
    assert only.diameter_mm == 185.0 and only.diameter_reason == "only_front"


def test_open_split_mask_removes_a_strip_and_keeps_the_disc():
    from sunkit.measure.occlusion import open_split_mask

    yy, xx = np.mgrid[:200, :200]
    disc = (yy - 70) ** 2 + (xx - 100) ** 2 <= 60**2
    strip = (np.abs(xx - 100) <= 2) & (yy > 100) & (yy < 190)  # a 5 px stem below the disc (opening: 7 px)
    opened = open_split_mask(disc | strip, 0.05)
    assert not opened[150:190].any()  # the strip is gone
    assert np.count_nonzero(opened ^ disc) <= 0.01 * disc.sum()  # the disc is left as it was
    assert open_split_mask(disc | strip, 0.0) is not None and open_split_mask(disc | strip, 0.0)[170, 100]
    with pytest.raises(ValidationError, match="depth_split_open_frac"):
        MeasureConfig(depth_split_open_frac=1.5)


def test_a_thin_spill_onto_a_nearer_leaf_is_split_off_when_its_barrier_pixels_count():
    import cv2

    from sunkit.measure.occlusion import depth_split

    cap, masks = _leaf(0.4)
    grown = cv2.dilate(masks[0].astype(np.uint8), np.ones((9, 9), np.uint8)).astype(bool)
    spill = grown & ~masks[0] & (cap.depth == 400)  # 4 px onto the leaf
    depth = cap.depth.copy()
    rng = np.random.default_rng(0)
    depth[spill] = rng.integers(360, 440, int(spill.sum()))  # a leaf's ragged depth: every pixel a barrier
    m = masks.copy()
    m[0] |= spill
    cap = Capture(cap.color, depth, cap.intrinsics, plant_id="t", view=None)
    share = spill.sum() / m[0].sum()
    assert 0.03 < share < 0.1
    z = depth.astype(float)
    kw = dict(margin_mm=30.0, jump_mm=15.0, min_share=0.03)
    assert depth_split(z, m[0], cap.intrinsics, **kw) is None  # non-barrier pixels only: nothing departs
    split = depth_split(z, m[0], cap.intrinsics, count_barriers=True, **kw)
    assert split is not None and split.removed_fraction == pytest.approx(share, abs=0.01)
    assert not (split.mask & spill).any()
    vm = measure_view(cap, m, view="front")  # the default counts them
    assert vm.ok and {"mask_depth_split", "outline_occluded"} <= set(vm.flags.split(";"))
    assert vm.diameter_mm == pytest.approx(200.0, rel=0.015)
    old = measure_view(cap, m, view="front", config=MeasureConfig(depth_split_count_barriers=False))
    assert "mask_depth_split" not in old.flags.split(";")
    with pytest.raises(ValidationError, match="depth_split_count_barriers"):
        MeasureConfig(depth_split_count_barriers="yes")


def test_a_spill_under_3_percent_onto_a_head_behind_is_split_off():
    # a model's front mask that runs 2 % onto a neighbour's disc behind the target: its outline
    # points are placed on the disc's surface at the spill's image positions and widen the ellipse
    cap, masks, share = _neighbour(800, dx=54, r_px=8)
    assert 0.01 < share < 0.03
    vm = measure_view(cap, masks, view="front")
    assert vm.ok and "mask_depth_split" in vm.flags.split(";")
    assert vm.mask_split_fraction == pytest.approx(share, abs=0.005)
    assert vm.diameter_mm == pytest.approx(200.0, rel=0.01)
    old = measure_view(cap, masks, view="front", config=MeasureConfig(depth_split_min_share=0.03))
    assert "mask_depth_split" not in old.flags.split(";")
    assert old.diameter_mm > 210.0
