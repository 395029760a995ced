"""Regression: accuracy of measure_view + fuse_plant on a small fixed set of independent scenes.

The scenes come from ``sunkit.synth.independent`` (a generator that shares no code with the rest
of sunkit.synth: other head shapes, cameras and noise), 640x480, fixed seed. The thresholds are the
project's accuracy targets for the front-view diameter and the rim thickness.
"""

from __future__ import annotations

import numpy as np
import pytest

from sunkit.measure import fuse_plant, measure_view
from sunkit.synth.independent import make_pair


@pytest.fixture(scope="module")
def results():
    rng = np.random.default_rng(11)
    rows = []
    for i in range(8):
        scenes = make_pair(rng, f"r{i}", camera="d435")
        views = [measure_view(s.capture, s.masks, view=s.view) for s in scenes]
        rows.append((fuse_plant(views), scenes[0].diameter_mm, scenes[0].thickness_mm))
    return rows


def test_regression_every_view_measures(results):
    assert all(pm.n_views == 2 for pm, _, _ in results)


def test_regression_front_diameter_mape_within_1_percent(results):
    err = [abs(pm.diameter_front_mm - d) / d for pm, d, _ in results]
    assert 100 * np.mean(err) <= 1.0


def test_regression_thickness_mape_within_5_percent(results):
    err = [abs(pm.thickness_mm - t) / t for pm, _, t in results]
    assert 100 * np.mean(err) <= 5.0


def test_regression_flat_band_fit_is_replaced_by_the_silhouette_radius():
    # independent scenes seed 2, plant 31: a thin (11 mm) rim seen by the time-of-flight camera,
    # whose band fits far too flat (radius 171 mm for 126). The silhouette-radius refit has the
    # more planar outline and is kept; with the fitted radius the thickness came out at 41 mm.
    rng = np.random.default_rng(2)
    for i in range(32):
        scenes = make_pair(rng, f"q{i:04d}")
    side = next(s for s in scenes if s.view == "side")
    vm = measure_view(side.capture, side.masks, view="side")
    assert vm.status == "ok", vm.error
    assert "band_radius_from_silhouette" in vm.flags
    assert abs(vm.thickness_mm / side.thickness_mm - 1) < 0.2
