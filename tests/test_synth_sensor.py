"""Depth-sensor model: noise growing with z squared, dropouts, quantisation."""

from dataclasses import replace

import numpy as np
import pytest

from sunkit.synth.sensor import DepthSensor, apply_depth_sensor, axial_noise_rms_mm

QUIET = DepthSensor(speckle_fraction=0.0, flying_prob=0.0, blob_rate=0.0)


def test_axial_noise_rms_mm_scales_with_z_squared():
    s = DepthSensor()
    assert axial_noise_rms_mm(1000.0, s) / axial_noise_rms_mm(500.0, s) == pytest.approx(4.0)


def test_axial_noise_rms_mm_d435_is_about_1mm_at_half_a_metre():
    s = DepthSensor(depth_fx_px=390.0, baseline_mm=50.0)
    assert 0.8 < axial_noise_rms_mm(500.0, s) < 1.3
    assert 3.0 < axial_noise_rms_mm(1000.0, s) < 4.5


@pytest.mark.parametrize("z_mm", [500.0, 1000.0])
def test_apply_depth_sensor_measured_noise_matches_model(z_mm):
    z = np.full((200, 200), z_mm)
    d = apply_depth_sensor(z, np.ones_like(z), np.random.default_rng(0), QUIET)
    err = d.astype(float) - z_mm  # depth_scale 0.001: one unit = 1 mm
    expected = np.sqrt(axial_noise_rms_mm(z_mm, QUIET) ** 2 + 1.0 / 12.0)  # + quantisation
    assert err.std() == pytest.approx(expected, rel=0.1)
    assert abs(err.mean()) < 0.3


def test_apply_depth_sensor_drops_grazing_angles():
    z = np.full((50, 50), 600.0)
    cos = np.full_like(z, np.cos(np.radians(88.0)))
    d = apply_depth_sensor(z, cos, np.random.default_rng(0), QUIET)
    assert (d == 0).all()


def test_apply_depth_sensor_sky_and_near_range_are_zero():
    z = np.full((20, 20), np.inf)
    z[:10] = 100.0  # closer than the minimum range
    d = apply_depth_sensor(z, np.ones_like(z), np.random.default_rng(0), QUIET)
    assert d.dtype == np.uint16 and (d == 0).all()


def test_apply_depth_sensor_flying_pixels_between_surfaces():
    z = np.full((60, 60), 500.0)
    z[:, 30:] = 1500.0
    s = replace(QUIET, flying_prob=1.0, noise_scale=0.0)
    d = apply_depth_sensor(z, np.ones_like(z), np.random.default_rng(0), s).astype(float)
    edge = d[:, 29:31]  # the two pixels either side of the step
    between = (edge > 510) & (edge < 1490)
    assert between.mean() > 0.9
    assert np.all(d[:, :25] == 500) and np.all(d[:, 35:] == 1500)


def test_apply_depth_sensor_same_rng_same_output():
    z = np.full((40, 40), 700.0)
    a = apply_depth_sensor(z, np.ones_like(z), np.random.default_rng(5), DepthSensor())
    b = apply_depth_sensor(z, np.ones_like(z), np.random.default_rng(5), DepthSensor())
    assert np.array_equal(a, b)
