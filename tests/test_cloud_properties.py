"""Property-based tests of the geometry building blocks (hypothesis)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from sunkit.cloud import Cylinder, fit_height_surface, mask_boundary_px, pixel_rays, standardize_pose
from sunkit.io import Intrinsics
from sunkit.measure import fit_ellipse

SETTINGS = settings(max_examples=25, deadline=None)


@SETTINGS
@given(
    f=st.floats(200, 1500),
    u=st.floats(0, 1279),
    v=st.floats(0, 719),
    z=st.floats(300, 2000),
)
def test_pixel_rays_project_back_to_the_pixel(f, u, v, z):
    intr = Intrinsics(width=1280, height=720, fx=f, fy=f * 1.01, cx=640.2, cy=359.7)
    p = pixel_rays(np.array([[u, v]]), intr)[0] * z
    assert np.isclose(p[2], z)
    assert np.isclose(p[0] / p[2] * intr.fx + intr.cx, u)
    assert np.isclose(p[1] / p[2] * intr.fy + intr.cy, v)


@SETTINGS
@given(r0=st.integers(0, 20), c0=st.integers(0, 20), h=st.integers(1, 15), w=st.integers(1, 15))
def test_mask_boundary_px_rectangle_has_perimeter_cracks(r0, c0, h, w):
    m = np.zeros((40, 40), bool)
    m[r0 : r0 + h, c0 : c0 + w] = True
    b = mask_boundary_px(m)
    assert len(b) == 2 * (h + w)
    assert np.isclose(b[:, 0].min(), c0 - 0.5) and np.isclose(b[:, 0].max(), c0 + w - 0.5)


@SETTINGS
@given(
    a=st.floats(40, 160),
    ratio=st.floats(0.6, 1.0),
    phi=st.floats(-3.0, 3.0),
    rot=st.floats(-3.0, 3.0),
    tx=st.floats(-500, 500),
    ty=st.floats(-500, 500),
)
def test_fit_ellipse_axes_invariant_to_rigid_motion(a, ratio, phi, rot, tx, ty):
    s = np.linspace(0, 2 * np.pi, 400, endpoint=False)
    x, y = a * np.cos(s), a * ratio * np.sin(s)
    xy = np.column_stack([x * np.cos(phi) - y * np.sin(phi), x * np.sin(phi) + y * np.cos(phi)])
    R = np.array([[np.cos(rot), -np.sin(rot)], [np.sin(rot), np.cos(rot)]])
    (_, _, a1, b1, _), _ = fit_ellipse(xy)
    (cx, cy, a2, b2, _), _ = fit_ellipse(xy @ R.T + (tx, ty))
    assert np.isclose(a1, a, rtol=1e-6) and np.isclose(b1, a * ratio, rtol=1e-6)
    assert np.isclose(a2, a1, rtol=1e-6) and np.isclose(b2, b1, rtol=1e-6)
    assert np.isclose(cx, tx, atol=1e-5) and np.isclose(cy, ty, atol=1e-5)


@SETTINGS
@given(seed=st.integers(0, 10_000), z=st.floats(300, 1500))
def test_standardize_pose_is_a_proper_rotation_with_sign_rule(seed, z):
    rng = np.random.default_rng(seed)
    p = rng.normal(0, 1, (300, 3)) * (40, 20, 3) @ np.linalg.qr(rng.normal(size=(3, 3)))[0].T + (0, 0, z)
    pose = standardize_pose(p)
    R = pose.rotation
    assert np.allclose(R @ R.T, np.eye(3), atol=1e-9)
    assert np.isclose(np.linalg.det(R), 1.0)
    assert pose.normal @ -pose.center >= 0
    assert np.allclose(pose.to_camera(pose.points), p, atol=1e-8)


@SETTINGS
@given(seed=st.integers(0, 10_000))
def test_height_surface_ray_hits_lie_on_the_surface(seed):
    rng = np.random.default_rng(seed)
    s, t = rng.uniform(-60, 60, (2, 800))
    k = rng.uniform(-2e-3, 2e-3, 3)
    h = k[0] * s * s + k[1] * s * t + k[2] * t * t
    p = np.column_stack([s, t, rng.uniform(500, 900) - h])
    surf = fit_height_surface(p, degree=2)
    rays = np.column_stack([rng.uniform(-0.05, 0.05, (20, 2)), np.ones(20)])
    x, hit = surf.intersect_rays(rays)
    assert np.all(np.abs(surf.residuals(x[hit])) < 1e-6)


@SETTINGS
@given(r=st.floats(30, 200), k=st.floats(-0.3, 0.3), tilt=st.floats(-0.4, 0.4), z=st.floats(400, 1500))
def test_cylinder_ray_hits_lie_on_the_cone(r, k, tilt, z):
    axis = np.array([0.0, np.cos(tilt), np.sin(tilt)])
    cyl = Cylinder(point=np.array([0.0, 0.0, z]), axis=axis, radius_mm=r, scale_mm=0.0, n_inliers=0, slope=k)
    rays = np.column_stack([np.linspace(-0.05, 0.05, 15), np.zeros(15), np.ones(15)])
    x, hit = cyl.intersect_rays(rays)
    assert hit.any()
    assert np.allclose(cyl.residuals(x[hit]), 0.0, atol=1e-6)
