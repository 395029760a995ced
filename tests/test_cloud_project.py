"""sunkit.cloud.project: back-projection, pixel rays, mask and polygon boundaries."""

from __future__ import annotations

import numpy as np
import pytest
from test_measure_helpers import intrinsics

from sunkit.cloud import back_project, mask_boundary_px, pixel_rays, polygon_boundary_px, touches_border
from sunkit.errors import ValidationError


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
