"""Tests of sunkit.measure on analytic ray-cast heads: diameter, thickness, invariance, bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_measure_helpers import intrinsics, render_head, rotation

import sunkit.measure.view as view_module
from sunkit.errors import ValidationError
from sunkit.io import Capture
from sunkit.measure import (
    MeasureConfig,
    ViewMeasurement,
    disc_tilt,
    fit_ellipse,
    fuse_plant,
    load_config,
    measure_diameter,
    measure_view,
    save_config,
)

INTR = intrinsics(320, 240, 300.0)


def _front(center=(0.0, 0.0, 600.0), axis=(0.0, 0.0, -1.0), r=100.0, noise=0.0, seed=0):
    return render_head(INTR, center=np.array(center), axis=np.array(axis), radius_mm=r, thickness_mm=30.0,
                       noise_mm=noise, rng=np.random.default_rng(seed))


def _side(center=(0.0, 0.0, 900.0), towards_deg=12.0, r=100.0, t=30.0, roll_deg=0.0, noise=0.0, seed=0):
    axis = rotation([1, 0, 0], towards_deg) @ np.array([0.0, -1.0, 0.0])
    axis = rotation([0, 0, 1], roll_deg) @ axis
    return render_head(INTR, center=np.array(center), axis=axis, radius_mm=r, thickness_mm=t, noise_mm=noise,
                       rng=np.random.default_rng(seed))


def test_measure_view_front_disc_200mm_within_half_percent():
    cap, masks = _front()
    vm = measure_view(cap, masks, view="front")
    assert vm.status == "ok" and vm.flags == ""
    assert vm.diameter_mm == pytest.approx(200.0, rel=0.005)
    assert math.isnan(vm.thickness_mm)
    assert vm.tilt_camera_deg == pytest.approx(0.0, abs=0.5)


def test_measure_view_front_rotated_disc_keeps_diameter():
    for ang, ax in ((25.0, [1, 0, 0]), (-20.0, [0, 1, 0]), (15.0, [1, 1, 0])):
        axis = rotation(ax, ang) @ np.array([0.0, 0.0, -1.0])
        cap, masks = _front(axis=axis)
        vm = measure_view(cap, masks, view="front")
        assert vm.diameter_mm == pytest.approx(200.0, rel=0.006), ang
        assert vm.tilt_camera_deg == pytest.approx(abs(ang), abs=1.0)


def test_measure_view_front_translation_invariant():
    d = [measure_view(*_front(center=c), view="front").diameter_mm for c in ((0, 0, 600), (60, -40, 650), (-50, 30, 700))]
    assert np.ptp(d) < 1.5


def test_measure_view_front_noise_robust():
    vm = measure_view(*_front(noise=2.0, seed=3), view="front")
    assert vm.diameter_mm == pytest.approx(200.0, rel=0.01)


def test_measure_view_side_cylinder_thickness_and_diameter():
    cap, masks = _side()
    vm = measure_view(cap, masks, view="side")
    assert vm.status == "ok", vm.error
    assert vm.thickness_mm == pytest.approx(30.0, rel=0.04)
    assert vm.diameter_mm == pytest.approx(200.0, rel=0.04)
    assert vm.axis_source in ("disc", "band")


def test_measure_view_side_rotation_and_translation_invariant():
    t = [
        measure_view(*_side(center=c, towards_deg=b, roll_deg=r), view="side").thickness_mm
        for c, b, r in (((0, 0, 900), 12, 0), ((80, 40, 950), 20, 10), ((-60, -30, 850), 6, -8))
    ]
    np.testing.assert_allclose(t, 30.0, rtol=0.05)


def test_measure_view_side_noise_robust():
    vm = measure_view(*_side(noise=2.0, seed=4), view="side")
    assert vm.thickness_mm == pytest.approx(30.0, rel=0.08)


def test_measure_view_empty_mask_fails_with_reason():
    cap, masks = _front()
    vm = measure_view(cap, np.zeros_like(masks), view="front")
    assert vm.status == "failed" and "empty" in vm.error
    assert math.isnan(vm.diameter_mm)


def test_measure_view_zero_depth_in_mask_fails_with_reason():
    cap, masks = _front()
    depth = cap.depth.copy()
    depth[masks[0]] = 0
    vm = measure_view(Capture(cap.color, depth, cap.intrinsics), masks, view="front")
    assert vm.status == "failed" and "valid depth points" in vm.error
    assert "too_few_points" in vm.flags and "low_depth_fill" in vm.flags


def test_measure_view_side_without_edge_fails_no_edge_visible():
    cap, masks = _side()
    masks = masks.copy()
    masks[1] = False
    vm = measure_view(cap, masks, view="side")
    assert vm.status == "failed" and "not visible" in vm.error
    assert "no_edge_visible" in vm.flags


def test_measure_view_nan_like_garbage_depth_never_crashes():
    cap, masks = _front()
    rng = np.random.default_rng(7)
    depth = rng.integers(0, 65535, cap.depth.shape).astype(np.uint16)
    vm = measure_view(Capture(cap.color, depth, cap.intrinsics), masks, view="front")
    assert vm.status in ("ok", "failed")


def test_measure_view_flags_border_and_keeps_diameter():
    cap, masks = _front(center=(0.0, 0.0, 230.0))  # a 200 mm disc at 0.23 m is cut by the frame
    vm = measure_view(cap, masks, view="front")
    assert "mask_touches_border" in vm.flags
    assert vm.diameter_mm == pytest.approx(200.0, rel=0.01)  # the cut-off outline is not used


def test_measure_view_implausible_size_fails_with_value_in_error():
    vm = measure_view(*_front(r=20.0, center=(0.0, 0.0, 300.0)), view="front")
    assert vm.status == "failed" and "implausible_diameter" in vm.flags
    assert "diameter 40." in vm.error and math.isnan(vm.diameter_mm)


def test_measure_view_bad_arguments_raise_validation_error():
    cap, masks = _front()
    with pytest.raises(ValidationError, match="view"):
        measure_view(cap, masks, view="top")
    with pytest.raises(ValidationError, match="masks must have shape"):
        measure_view(cap, masks[0], view="front")


def test_measure_view_accepts_polygons():
    from sunkit.io import LabelInstance, polygons_from_mask

    cap, masks = _front()
    inst = [LabelInstance(0, p) for p in polygons_from_mask(masks[0])]
    vm = measure_view(cap, masks, view="front", polygons=inst)
    assert vm.diameter_mm == pytest.approx(200.0, rel=0.005)


def test_measure_diameter_ellipse_ignores_dents():
    phi = np.linspace(0, 2 * np.pi, 2000, endpoint=False)
    r = np.ones_like(phi)
    for c in np.linspace(0, 2 * np.pi, 12, endpoint=False):  # petal dents of 8 mm
        r = np.where(np.abs(np.angle(np.exp(1j * (phi - c)))) < 0.12, 1 - 8 / 110.0, r)
    xy = np.column_stack([110 * r * np.cos(phi), 100 * r * np.sin(phi)])
    pts = np.column_stack([xy, np.full(len(xy), 500.0)])
    res = measure_diameter(pts, normal=np.array([0, 0, -1.0]), envelope_tol_mm=0.5)
    assert res.ellipse_major_mm == pytest.approx(220.0, rel=0.002)
    assert res.ellipse_minor_mm == pytest.approx(200.0, rel=0.004)
    assert res.hull_diameter_mm == pytest.approx(220.0, rel=0.002)
    assert res.circle_diameter_mm < res.ellipse_major_mm


def test_fit_ellipse_recovers_orientation():
    phi = np.linspace(0, 2 * np.pi, 500, endpoint=False)
    a, b, th = 80.0, 60.0, np.radians(30)
    x, y = a * np.cos(phi), b * np.sin(phi)
    xy = np.column_stack([x * np.cos(th) - y * np.sin(th) + 5, x * np.sin(th) + y * np.cos(th) - 3])
    (cx, cy, aa, bb, ang), w = fit_ellipse(xy)
    assert (cx, cy, aa, bb) == pytest.approx((5, -3, 80, 60), abs=1e-6)
    assert ang == pytest.approx(th, abs=1e-6)
    assert w.all()


def test_disc_tilt_angles():
    assert disc_tilt(np.array([0, 0, -1.0])) == pytest.approx((0.0, 0.0))
    cam, hor = disc_tilt(np.array([0, -1.0, -1.0]))  # facing the camera and upwards at 45 deg
    assert cam == pytest.approx(45.0) and hor == pytest.approx(45.0)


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
    pm = fuse_plant([hidden, s], fuse="front")
    assert pm.diameter_mm == 196.0 and "front_outline_occluded" in pm.flags


def test_fuse_plant_ignores_failed_views():
    f = ViewMeasurement("p1", "front", status="failed", error="empty")
    s = ViewMeasurement("p1", "side", diameter_mm=196.0, thickness_mm=30.0)
    pm = fuse_plant([f, s])
    assert pm.diameter_mm == 196.0 and math.isnan(pm.diameter_front_mm) and pm.n_views == 1
    assert math.isnan(fuse_plant([], plant_id="x").diameter_mm)


def test_fuse_plant_rejects_bad_fuse():
    with pytest.raises(ValidationError, match="fuse"):
        fuse_plant([], fuse="median")


def test_measure_config_yaml_round_trip(tmp_path):
    cfg = MeasureConfig(sector_deg=3.0, diameter_method="hull")
    save_config(tmp_path / "m.yaml", cfg)
    assert load_config(tmp_path / "m.yaml") == cfg
    with pytest.raises(ValidationError, match="diameter_method"):
        MeasureConfig(diameter_method="median")


def test_view_measurement_to_dict_has_contract_columns():
    d = measure_view(*_front(), view="front").to_dict()
    for k in ("plant_id", "view", "diameter_mm", "thickness_mm", "n_points", "status", "error", "flags"):
        assert k in d
    assert "params" not in d


def _embed(cap: Capture, masks: np.ndarray, left: int, top: int, right: int, bottom: int):
    """The same capture inside a larger image: zero depth around it, principal point moved with it."""
    from dataclasses import replace

    h, w = cap.depth.shape
    pad = ((top, bottom), (left, right))
    intr = replace(cap.intrinsics, width=w + left + right, height=h + top + bottom,
                   cx=cap.intrinsics.cx + left, cy=cap.intrinsics.cy + top)
    big = Capture(np.pad(cap.color, (*pad, (0, 0))), np.pad(cap.depth, pad), intr, plant_id=cap.plant_id)
    return big, np.pad(masks, ((0, 0), *pad))


@pytest.mark.parametrize("view", ["front", "side"])
@pytest.mark.parametrize("with_polygons", [False, True])
def test_measure_view_is_unchanged_by_image_margins(view, with_polygons):
    """measure_view works in the window around the regions: margins of empty image around the same
    pixels (principal point moved with them) give the same numbers, from masks or from polygons."""
    from sunkit.io import LabelInstance, polygons_from_mask

    cap, masks = _front(noise=0.5) if view == "front" else _side(noise=0.5)
    big, big_masks = _embed(cap, masks, 37, 11, 90, 64)

    def polys(m):
        if not with_polygons:
            return None
        return [LabelInstance(c, p) for c in (0, 1) for p in polygons_from_mask(m[c])]

    a = measure_view(cap, masks, view=view, polygons=polys(masks))
    b = measure_view(big, big_masks, view=view, polygons=polys(big_masks))
    assert a.status == b.status == "ok"
    for name in ("diameter_mm", "thickness_mm", "tilt_camera_deg", "n_points", "fill_fraction"):
        va, vb = getattr(a, name), getattr(b, name)
        assert (math.isnan(va) and math.isnan(vb)) or va == pytest.approx(vb, rel=1e-9, abs=1e-9), name
    assert a.flags == b.flags


def test_measure_view_axis_search_subset_keeps_thickness():
    cap, masks = _side(noise=0.5)
    full = measure_view(cap, masks, view="side", config=MeasureConfig(axis_search_points=0))
    sub = measure_view(cap, masks, view="side", config=MeasureConfig(axis_search_points=100))
    assert full.n_points > 300  # every 4th point or so enters the axis search
    assert sub.thickness_mm == pytest.approx(full.thickness_mm, rel=0.01)
    assert sub.diameter_mm == pytest.approx(full.diameter_mm, rel=0.01)
    with pytest.raises(ValidationError, match="axis_search_points"):
        MeasureConfig(axis_search_points=-1)


def _with_blob(cap: Capture, masks: np.ndarray, rows, cols, depth_units: int):
    """A copy with an extra surface-mask fragment at the given pixels and depth (sensor units)."""
    depth = cap.depth.copy()
    depth[rows, cols] = depth_units
    m = masks.copy()
    m[0, rows, cols] = True
    return Capture(cap.color, depth, cap.intrinsics, plant_id=cap.plant_id), m


def test_measure_view_drops_a_stray_fragment_on_the_background():
    from sunkit.io import LabelInstance, polygons_from_mask

    cap, masks = _front()
    clean = measure_view(cap, masks, view="front")
    # a model's stray blob beside the disc, on a background 3 m away
    bad_cap, bad_masks = _with_blob(cap, masks, slice(110, 125), slice(20, 35), 3000)
    assert "stray_fragments_dropped" not in clean.flags
    for use_polygons in (False, True):
        polys = [LabelInstance(c, p) for c in (0, 1) for p in polygons_from_mask(bad_masks[c])] if use_polygons else None
        ref = [LabelInstance(c, p) for c in (0, 1) for p in polygons_from_mask(masks[c])] if use_polygons else None
        vm = measure_view(bad_cap, bad_masks, view="front", polygons=polys)
        assert "stray_fragments_dropped" in vm.flags
        assert vm.diameter_mm == pytest.approx(measure_view(cap, masks, view="front", polygons=ref).diameter_mm, rel=1e-6)
    kept = measure_view(bad_cap, bad_masks, view="front", config=MeasureConfig(stray_margin=0))
    assert kept.diameter_mm > 1.2 * clean.diameter_mm  # what the blob does when it is kept


def test_drop_stray_fragments_keeps_fragments_at_the_head_depth():
    from sunkit.measure import drop_stray_fragments

    cap, masks = _front()
    # a separate fragment at the disc's own depth (a piece cut off by a petal) stays
    near_cap, near_masks = _with_blob(cap, masks, slice(110, 125), slice(20, 35), int(cap.depth[masks[0]].mean()))
    out, _, n = drop_stray_fragments(near_masks, near_cap.depth, near_cap.intrinsics.fx,
                                     mm_per_unit=near_cap.intrinsics.mm_per_unit)
    assert n == 0 and out is near_masks
    far_cap, far_masks = _with_blob(cap, masks, slice(110, 125), slice(20, 35), 3000)
    out, _, n = drop_stray_fragments(far_masks, far_cap.depth, far_cap.intrinsics.fx,
                                     mm_per_unit=far_cap.intrinsics.mm_per_unit)
    assert n == 1 and np.array_equal(out, masks) and far_masks[0, 115, 25]  # the input is not modified
    with pytest.raises(ValidationError, match="stray_margin"):
        MeasureConfig(stray_margin=-1)


def test_drop_stray_fragments_in_a_window_matches_the_whole_image():
    from sunkit.io import LabelInstance, polygons_from_mask
    from sunkit.measure import drop_stray_fragments
    from sunkit.measure.view import _roi

    cap, masks = _front()
    far_cap, far_masks = _with_blob(cap, masks, slice(110, 125), slice(20, 35), 3000)
    polys = [LabelInstance(c, p) for c in (0, 1) for p in polygons_from_mask(far_masks[c])]
    kw = dict(mm_per_unit=far_cap.intrinsics.mm_per_unit)
    full, full_polys, n_full = drop_stray_fragments(far_masks, far_cap.depth, far_cap.intrinsics.fx, polys, **kw)
    y0, y1, x0, x1 = _roi(far_masks, 1)
    h, w = far_masks.shape[1:]
    assert (y1 - y0) * (x1 - x0) < h * w  # a real window
    win, win_polys, n_win = drop_stray_fragments(
        far_masks[:, y0:y1, x0:x1], far_cap.depth[y0:y1, x0:x1], far_cap.intrinsics.fx, polys,
        image_size=(w, h), origin=(x0, y0), **kw,
    )
    assert n_win == n_full == 1
    assert np.array_equal(win, full[:, y0:y1, x0:x1])
    assert len(win_polys) == len(full_polys) == len(polys) - 1


def test_measure_thickness_reports_points_on_both_boundary_planes(monkeypatch):
    cap, masks = _side()
    vm = measure_view(cap, masks, view="side")
    assert vm.status == "ok" and "thickness_withheld_boundary_hidden" not in vm.flags
    # a clean band: both boundary curves are fully visible, each plane carries many outline points
    seen = []
    orig = view_module.measure_thickness

    def spy(*a, **k):
        res = orig(*a, **k)
        seen.append(res)
        return res

    monkeypatch.setattr(view_module, "measure_thickness", spy)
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


def test_measure_config_rejects_negative_min_curve_points():
    with pytest.raises(ValidationError, match="min_curve_points"):
        MeasureConfig(min_curve_points=-1)


def _occluded_front(leaf_depth: int):
    """The 200 mm front disc at 600 mm with a leaf in front of its left 30 % (depth ``leaf_depth``, 0 = none)."""
    cap, masks = _front()
    depth = cap.depth.copy()
    depth[depth == 0] = 1500  # a background behind the head
    xs = np.nonzero(masks[0].any(0))[0]
    cut = int(xs.min() + 0.3 * (xs.max() - xs.min()))
    leaf = np.zeros_like(masks[0])
    leaf[:, : cut + 1] = True
    leaf &= np.abs(np.arange(depth.shape[0]) - depth.shape[0] / 2)[:, None] < 90
    depth[leaf] = leaf_depth
    masks = masks.copy()
    masks[0] &= ~leaf
    return Capture(cap.color, depth, cap.intrinsics, plant_id="t", view=None), masks


def test_outline_occlusion_counts_a_nearer_surface_and_not_a_missing_depth():
    from sunkit.measure.view import outline_occlusion, region_boundary_px

    for leaf_depth, hidden_range, unknown_range in ((400, (0.15, 0.6), (0.0, 0.05)), (0, (0.0, 0.0), (0.15, 0.6))):
        cap, masks = _occluded_front(leaf_depth)
        uv = region_boundary_px(masks[0])
        hidden, unknown = outline_occlusion(cap.depth.astype(float), masks[0], uv, np.full(len(uv), 600.0),
                                            margin_mm=30.0)
        assert hidden_range[0] <= hidden <= hidden_range[1], leaf_depth
        assert unknown_range[0] <= unknown <= unknown_range[1], leaf_depth
    cap, masks = _front()
    uv = region_boundary_px(masks[0])
    assert outline_occlusion(cap.depth.astype(float), masks[0], uv, np.full(len(uv), 600.0), margin_mm=30.0)[0] == 0.0


def test_front_view_hidden_by_a_leaf_is_flagged():
    cap, masks = _occluded_front(400)
    vm = measure_view(cap, masks, view="front")
    assert vm.status == "ok" and "outline_occluded" in vm.flags.split(";")
    assert abs(vm.diameter_mm - 200.0) > 2.0  # part of the outline is the leaf's edge
    clear = measure_view(*_occluded_front(0), view="front")  # a leaf with no depth: cannot be told from a sky
    assert "outline_occluded" not in clear.flags.split(";")
    assert clear.diameter_mm == pytest.approx(vm.diameter_mm, rel=1e-9)  # the flag changes no number
    with pytest.raises(ValidationError, match="max_hidden_outline"):
        MeasureConfig(max_hidden_outline=0.0)
