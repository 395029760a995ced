"""Tests of sunkit.cloud: back-projection, boundaries, denoising, surface fits, fill, PCA pose."""

from __future__ import annotations

import numpy as np
import pytest
from test_measure_helpers import intrinsics

from sunkit.cloud import (
    back_project,
    denoise,
    depth_inliers,
    fill,
    fit_cylinder,
    fit_height_surface,
    fit_plane,
    mask_boundary_px,
    pixel_rays,
    polygon_boundary_px,
    standardize_pose,
    touches_border,
    voxel_downsample,
)
from sunkit.errors import MeasurementError, ValidationError


def test_back_project_plane_at_500mm_has_z_500():
    intr = intrinsics()
    depth = np.full((240, 320), 500.0)
    pts = back_project(depth, None, intr)
    assert pts.shape == (240 * 320, 3)
    np.testing.assert_allclose(pts[:, 2], 500.0)
    # the principal point maps to x = y = 0, one pixel right is 500 / fx mm
    c = back_project(depth, np.pad(np.ones((1, 2), bool), ((119, 120), (159, 159))), intr)
    np.testing.assert_allclose(sorted(c[:, 0]), [-0.5 * 500 / 300, 0.5 * 500 / 300])


def test_back_project_ignores_zero_and_nan_depth():
    intr = intrinsics()
    depth = np.full((240, 320), 500.0)
    depth[:10] = 0
    depth[10:20] = np.nan
    pts = back_project(depth, None, intr)
    assert len(pts) == 220 * 320 and np.all(np.isfinite(pts))


def test_back_project_erosion_and_flying_pixels_drop_border():
    intr = intrinsics()
    depth = np.full((240, 320), 500.0)
    depth[:, 200:] = 900.0  # a step: pixels on both sides fly
    mask = np.zeros((240, 320), bool)
    mask[50:150, 50:250] = True
    n_all = len(back_project(depth, mask, intr))
    n_ero = len(back_project(depth, mask, intr, erode_px=2))
    n_fly = len(back_project(depth, mask, intr, flying_mm=50.0))
    assert n_all == 100 * 200
    assert n_ero == 96 * 196
    assert n_fly == n_all - 2 * 100


def test_back_project_rejects_mismatched_mask():
    with pytest.raises(ValidationError, match="mask shape"):
        back_project(np.ones((4, 4)), np.ones((3, 4), bool), intrinsics(4, 4, 10.0))


def test_pixel_rays_reproject_to_their_pixels():
    intr = intrinsics()
    uv = np.array([[0.0, 0.0], [100.5, 37.25], [319.0, 239.0]])
    p = pixel_rays(uv, intr) * 700.0
    back = p[:, :2] / p[:, 2:] * intr.fx + (intr.cx, intr.cy)
    np.testing.assert_allclose(back, uv)


def test_mask_boundary_px_square_lies_on_pixel_edges():
    m = np.zeros((20, 20), bool)
    m[5:15, 4:12] = True  # columns 4..11, rows 5..14
    b = mask_boundary_px(m)
    assert b[:, 0].min() == pytest.approx(3.5) and b[:, 0].max() == pytest.approx(11.5)
    assert b[:, 1].min() == pytest.approx(4.5) and b[:, 1].max() == pytest.approx(14.5)
    assert len(b) == 2 * (8 + 10)


def test_mask_boundary_px_empty_mask_is_empty():
    assert mask_boundary_px(np.zeros((5, 5), bool)).shape == (0, 2)


def test_polygon_boundary_px_uses_pixel_edge_convention():
    # the unit square [2, 6] x [3, 7] in continuous pixel coordinates (pixel i spans [i, i + 1))
    poly = np.array([[2, 3], [6, 3], [6, 7], [2, 7]], float) / (10.0, 10.0)
    b = polygon_boundary_px([poly], 10, 10, step_px=0.5)
    assert b[:, 0].min() == pytest.approx(1.5) and b[:, 0].max() == pytest.approx(5.5)
    assert len(b) == 32


def test_touches_border_detects_edge_pixels():
    m = np.zeros((10, 10), bool)
    m[4:6, 4:6] = True
    assert not touches_border(m)
    m[0, 5] = True
    assert touches_border(m)


def test_voxel_downsample_keeps_one_point_per_voxel():
    rng = np.random.default_rng(0)
    p = rng.uniform(0, 10, (2000, 3))
    idx = voxel_downsample(p, voxel_mm=5.0)
    assert len(idx) == 8
    assert np.all(np.diff(idx) > 0)


def test_denoise_removes_far_outliers_and_returns_indices():
    rng = np.random.default_rng(1)
    p = np.column_stack([rng.uniform(0, 100, 3000), rng.uniform(0, 100, 3000), rng.normal(500, 0.5, 3000)])
    p[:20, 2] += 300.0
    res = denoise(p, sor_k=10, sor_std=2.0, radius_mm=10.0, min_neighbors=3, cluster_mm=15.0)
    assert not np.any(res.indices < 20)
    np.testing.assert_array_equal(res.points, p[res.indices])
    assert len(res) > 2800


def test_depth_inliers_rejects_spikes_and_border():
    rng = np.random.default_rng(2)
    depth = 500.0 + rng.normal(0, 0.5, (60, 80))
    mask = np.zeros((60, 80), bool)
    mask[10:50, 10:70] = True
    depth[30, 40] = 560.0
    inl = depth_inliers(depth, mask, erode_px=2)
    assert not inl[30, 40]
    assert not inl[10, 10] and inl[20, 20]
    assert not np.any(inl & ~mask)


def test_depth_inliers_all_zero_depth_gives_nothing():
    mask = np.ones((20, 20), bool)
    assert not depth_inliers(np.zeros((20, 20)), mask).any()


def test_fit_plane_recovers_tilted_plane_with_outliers():
    rng = np.random.default_rng(3)
    s, t = rng.uniform(-50, 50, (2, 3000))
    n = np.array([0.2, -0.1, -1.0])
    n /= np.linalg.norm(n)
    e1 = np.cross(n, [0, 1, 0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    p = np.array([0, 0, 600.0]) + s[:, None] * e1 + t[:, None] * e2 + rng.normal(0, 0.3, (3000, 1)) * n
    p[:300] += 40 * n  # 10 % gross outliers
    surf = fit_plane(p)
    assert abs(abs(surf.normal @ n) - 1) < 1e-4
    assert surf.normal[2] < 0  # towards the camera


def test_fit_height_surface_dome_and_ray_intersection():
    rng = np.random.default_rng(4)
    s, t = rng.uniform(-80, 80, (2, 4000))
    h = 10.0 * (1 - (s * s + t * t) / 80**2)
    p = np.column_stack([s, t, 700.0 - h])
    surf = fit_height_surface(p, degree=2)
    assert surf.scale_mm < 0.01
    rays = np.array([[0.0, 0.0, 1.0], [0.05, -0.03, 1.0]])
    x, hit = surf.intersect_rays(rays)
    assert hit.all()
    for q in x:
        assert q[2] == pytest.approx(700.0 - 10.0 * (1 - (q[0] ** 2 + q[1] ** 2) / 80**2), abs=0.01)


def test_fit_height_surface_too_few_points_raises():
    with pytest.raises(MeasurementError, match="at least"):
        fit_height_surface(np.zeros((5, 3)))


def test_fit_cylinder_recovers_radius_axis_and_taper():
    rng = np.random.default_rng(5)
    th = rng.uniform(-1.0, 1.0, 3000)
    t = rng.uniform(-20, 20, 3000)
    r = 100 + 0.1 * t
    p = np.column_stack([r * np.sin(th), t, 600 - r * np.cos(th)]) + rng.normal(0, 0.3, (3000, 3))
    fixed = fit_cylinder(p, axis=[0, 1, 0], taper=True)
    assert fixed.radius_mm == pytest.approx(100, abs=0.5)
    assert abs(fixed.slope) == pytest.approx(0.1, abs=0.02)
    free = fit_cylinder(p, taper=True)
    assert abs(free.axis @ [0, 1, 0]) > np.cos(np.radians(3))
    x, hit = fixed.intersect_rays(np.array([[0.0, 0.0, 1.0]]))
    assert hit[0] and x[0, 2] == pytest.approx(500, abs=1.0)


def test_fill_completes_holes_only_inside_mask():
    intr = intrinsics(80, 60, 100.0)
    depth = np.full((60, 80), 500.0)
    mask = np.zeros((60, 80), bool)
    mask[10:50, 10:70] = True
    depth[20:30, 20:30] = 0  # a hole
    surf = fit_plane(back_project(depth, mask, intr))
    pts, measured = fill(mask, intr, surf, depth_mm=depth)
    assert len(pts) == mask.sum()
    assert (~measured).sum() == 100
    np.testing.assert_allclose(pts[:, 2], 500.0, atol=1e-6)
    up, _ = fill(mask, intr, surf, upsample=2)
    assert len(up) == 4 * mask.sum()


def test_standardize_pose_sign_rule_and_axes():
    rng = np.random.default_rng(6)
    local = rng.normal(0, 1, (5000, 3)) * (30.0, 10.0, 1.0)
    ang = np.radians(35)
    R = np.array([[np.cos(ang), -np.sin(ang), 0], [np.sin(ang), np.cos(ang), 0], [0, 0, 1]])
    p = local @ R.T + (10, -20, 800)
    pose = standardize_pose(p)
    assert np.linalg.det(pose.rotation) == pytest.approx(1.0)
    assert pose.normal @ -pose.center > 0  # e3 towards the camera
    assert abs(pose.rotation[0] @ R[:, 0]) > 0.999
    assert pose.rotation[0, 0] >= 0
    assert pose.variances[0] > pose.variances[1] > pose.variances[2]
    np.testing.assert_allclose(pose.to_camera(pose.points), p, atol=1e-9)


def test_standardize_pose_rejects_nan():
    p = np.ones((10, 3))
    p[0, 0] = np.nan
    with pytest.raises(MeasurementError, match="NaN"):
        standardize_pose(p)
