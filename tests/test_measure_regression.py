"""Regression: accuracy of measure_view + fuse_plant on a small fixed set of independent scenes.

The scenes come from ``benchmarks/independent_scenes.py`` (a generator written apart from
sunkit.synth: other head shapes, cameras and noise), 640x480, fixed seed. The thresholds are the
project's accuracy targets for the front-view diameter and the rim thickness.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

from independent_scenes import make_pair  # noqa: E402

from sunkit.measure import fuse_plant, measure_view  # noqa: E402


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
