"""sunkit.cloud.cylinder: robust cylinders and cones through a band of points."""

from __future__ import annotations

import numpy as np
import pytest

from sunkit.cloud import fit_cylinder
from sunkit.cloud.cylinder import band_frame, search_band_axis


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


def test_search_band_axis_finds_the_axis_of_a_band_seen_from_the_side():
    rng = np.random.default_rng(7)
    th = rng.uniform(-1.0, 1.0, 2000)  # the front half of the circumference
    t = rng.uniform(-15, 15, 2000)
    up = np.array([0.0, -np.cos(np.radians(10)), -np.sin(np.radians(10))])  # head axis, 10 deg towards the camera
    lat = np.array([1.0, 0.0, 0.0])
    back = np.cross(up, lat)
    p = np.array([0, 0, 800.0]) + 100 * (np.sin(th)[:, None] * lat - np.cos(th)[:, None] * back) + t[:, None] * up
    _, band_lat, v, w = band_frame(p)
    assert abs(band_lat @ lat) > 0.999 and abs(v @ w) < 1e-12
    axis = search_band_axis(p)
    assert abs(axis @ up) > np.cos(np.radians(5))
