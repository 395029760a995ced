"""sunkit.cloud.height_surface: robust planes and quadric height fields, ray intersection."""

from __future__ import annotations

import numpy as np
import pytest

from sunkit.cloud import fit_height_surface, fit_plane, orient_towards_camera
from sunkit.cloud.height_surface import frame_from_normal
from sunkit.errors import MeasurementError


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


def test_fit_height_surface_frame_from_the_points_near_the_median_depth():
    # a half disc facing the camera (its lower half hidden) and, along its lower edge, a strip of
    # leaf 4 % of the points, 280 mm nearer: p0099 of field_tune11 in miniature
    rng = np.random.default_rng(5)
    r, a = 85.0 * np.sqrt(rng.uniform(0, 1, 4000)), rng.uniform(np.pi, 2 * np.pi, 4000)  # y < 0: upper half
    disc = np.column_stack([r * np.cos(a), r * np.sin(a), 800.0 + rng.normal(0, 2.0, 4000)])
    leaf = np.column_stack([rng.uniform(-80, 80, 170), rng.uniform(0, 6, 170), 520.0 + rng.normal(0, 3.0, 170)])
    p = np.vstack([disc, leaf])
    plain = fit_height_surface(p, degree=2)
    trimmed = fit_height_surface(p, degree=2, frame_trim_k=3.0)
    assert abs(plain.normal[2]) < 0.5  # the far strip turned the frame more than 60 degrees
    assert trimmed.normal[2] < -0.999  # the disc's own frame, towards the camera
    x, hit = trimmed.intersect_rays(np.array([[0.0, -0.05, 1.0]]))
    assert hit.all() and x[0, 2] == pytest.approx(800.0, abs=1.0)
    # without a far minority the trimmed frame is the plain one, but for the noise's own tails
    assert np.allclose(fit_height_surface(disc, frame_trim_k=3.0).normal, fit_height_surface(disc).normal, atol=1e-3)
    off, plain_disc = fit_height_surface(disc, frame_trim_k=0.0), fit_height_surface(disc)  # 0 = off
    assert np.array_equal(off.normal, plain_disc.normal) and np.array_equal(off.coeffs, plain_disc.coeffs)


def test_fit_height_surface_too_few_points_raises():
    with pytest.raises(MeasurementError, match="at least"):
        fit_height_surface(np.zeros((5, 3)))


def test_frame_from_normal_is_right_handed_and_orient_faces_the_camera():
    for n in (np.array([0.0, 0.0, -1.0]), np.array([0.95, 0.1, -0.3]), np.array([0.2, -0.7, -0.6])):
        n = n / np.linalg.norm(n)
        e1, e2 = frame_from_normal(n)
        np.testing.assert_allclose(np.column_stack([e1, e2, n]).T @ np.column_stack([e1, e2, n]), np.eye(3), atol=1e-12)
        np.testing.assert_allclose(np.cross(e1, e2), n, atol=1e-12)
    p = np.array([0.0, 0.0, 500.0])
    np.testing.assert_array_equal(orient_towards_camera(np.array([0.0, 0.0, 1.0]), p), [0.0, 0.0, -1.0])
    np.testing.assert_array_equal(orient_towards_camera(np.array([0.0, 0.0, -1.0]), p), [0.0, 0.0, -1.0])
