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


def _with_protrusions(n: int = 2000, seed: int = 1) -> np.ndarray:
    """A 200 x 180 mm ellipse outline whose lower third runs out into three petal-shaped lobes
    (a mask that ran into the head's own petals), with 0.2 mm noise; (n, 3) points at z = 500 mm."""
    phi = np.linspace(0, 2 * np.pi, n, endpoint=False)
    r = np.ones_like(phi)
    for c in (-2.0, -1.6, -1.2):  # lobes 35 mm out, about 0.25 rad wide each
        r = r + (35 / 95.0) * np.clip(1 - np.abs(np.angle(np.exp(1j * (phi - c)))) / 0.13, 0, None)
    xy = np.column_stack([100 * r * np.cos(phi), 90 * r * np.sin(phi)])
    xy += np.random.default_rng(seed).normal(0, 0.2, xy.shape)
    return np.column_stack([xy, np.full(n, 500.0)])


def test_consensus_start_keeps_protrusions_out_of_the_ellipse():
    pts = _with_protrusions()
    n = np.array([0, 0, -1.0])
    plain = measure_diameter(pts, normal=n, envelope_tol_mm=0.5)
    assert plain.diameter_mm > 215  # the lobes pull the envelope's fit (or the hull guard) outwards
    cons = measure_diameter(pts, normal=n, envelope_tol_mm=0.5, consensus_tol_mm=0.75)
    assert cons.ellipse_major_mm == pytest.approx(200.0, rel=0.01)
    assert cons.diameter_mm == pytest.approx(200.0, rel=0.01)  # the guard uses the points on the fit
    assert cons.hull_diameter_mm == pytest.approx(plain.hull_diameter_mm)  # reported as before
    assert 0.6 < cons.on_ellipse.mean() < 0.95  # the lobes are off the fit, the rest on it
    # a clean outline: the consensus start finds the same ellipse
    phi = np.linspace(0, 2 * np.pi, 800, endpoint=False)
    clean = np.column_stack([100 * np.cos(phi), 90 * np.sin(phi), np.full(len(phi), 500.0)])
    a = measure_diameter(clean, normal=n, envelope_tol_mm=0.5)
    b = measure_diameter(clean, normal=n, envelope_tol_mm=0.5, consensus_tol_mm=0.75)
    assert b.diameter_mm == pytest.approx(a.diameter_mm, abs=0.05)


def test_ellipse_consensus_setting_is_checked():
    from sunkit.errors import ValidationError
    from sunkit.measure import MeasureConfig

    assert MeasureConfig().ellipse_consensus_px == 0.0
    with pytest.raises(ValidationError, match="ellipse_consensus_px"):
        MeasureConfig(ellipse_consensus_px=-1.0)


def test_surface_frame_trim_setting_is_checked():
    from sunkit.errors import ValidationError
    from sunkit.measure import MeasureConfig

    assert MeasureConfig().surface_frame_trim_k == 0.0
    with pytest.raises(ValidationError, match="surface_frame_trim_k"):
        MeasureConfig(surface_frame_trim_k=-1.0)
