"""sunkit.measure.diameter: ellipse, hull and circle diameters of analytic outlines."""

from __future__ import annotations

import numpy as np
import pytest

from sunkit.measure import fit_ellipse, measure_diameter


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
