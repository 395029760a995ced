"""The uncertainty budget (sunkit.measure.uncertainty), its fusion, and the coverage statistic."""

from __future__ import annotations

import doctest
import math

import numpy as np
import pandas as pd
import pytest
from test_measure_helpers import front_head, side_head

import sunkit.measure.uncertainty as unc
import sunkit.stats.uncertainty as stats_unc
from sunkit.errors import ValidationError
from sunkit.measure import MeasureConfig, ViewMeasurement, fuse_plant, measure_view
from sunkit.stats import uncertainty_coverage

CFG = MeasureConfig()


def _front(**kw):
    base = dict(diameter_mm=200.0, depth_mm=600.0, fx_px=600.0, depth_noise_mm=1.0, tilt_deg=0.0, n_points=2500,
                fit_rms_mm=0.5, n_fit=800, config=CFG)
    return unc.front_diameter_budget(**{**base, **kw})


def _side(**kw):
    base = dict(thickness_mm=30.0, axis=np.array([0.0, -1.0, 0.0]), centre_mm=np.array([0.0, 0.0, 900.0]),
                fx_px=300.0, band_noise_mm=1.0, n_points=1000, rms_front_mm=0.5, n_front=40, rms_back_mm=0.5,
                n_back=40, axis_from_band=False, config=CFG)
    return unc.side_thickness_budget(**{**base, **kw})


def test_doctests_of_the_budget_and_the_coverage_pass():
    for module in (unc, stats_unc):
        failed, tried = doctest.testmod(module, optionflags=doctest.NORMALIZE_WHITESPACE)
        assert tried > 0 and failed == 0, module.__name__


def test_front_budget_terms_match_their_formulas():
    b = _front()
    px = 600.0 / 600.0
    assert b["boundary_mm"] == pytest.approx(math.sqrt(2) * CFG.u_edge_disc_px * px)
    assert b["depth_mm"] == pytest.approx(200.0 / 600.0 * 1.0 * math.sqrt(CFG.u_depth_corr_px / 2500))
    assert b["fit_mm"] == pytest.approx(0.5 * math.sqrt(8 / 800))
    assert b["u_mm"] == pytest.approx(math.sqrt(b["boundary_mm"] ** 2 + b["depth_mm"] ** 2 + b["fit_mm"] ** 2))


def test_front_budget_boundary_grows_with_the_pixel_footprint():
    near, far = _front(depth_mm=500.0), _front(depth_mm=1000.0)
    assert far["boundary_mm"] == pytest.approx(2 * near["boundary_mm"])


def test_front_budget_depth_term_grows_with_incidence():
    assert _front(tilt_deg=60.0)["depth_mm"] == pytest.approx(2 * _front(tilt_deg=0.0)["depth_mm"])


def test_side_budget_boundary_is_foreshortened_by_the_view_angle():
    # axis across the line of sight (sin psi = 1) vs 60 deg from it (sin psi = sin 60)
    across = _side()
    tilted_axis = np.array([0.0, -np.sin(np.radians(60)), -np.cos(np.radians(60))])
    tilted = _side(axis=tilted_axis)
    assert tilted["boundary_mm"] == pytest.approx(across["boundary_mm"] / np.sin(np.radians(60)))
    assert across["depth_mm"] == pytest.approx(0.0, abs=1e-12)  # cot 90 deg = 0
    assert tilted["depth_mm"] > 0


def test_side_budget_axis_term_only_for_an_axis_from_the_band():
    assert _side()["axis_mm"] == 0.0
    assert _side(axis_from_band=True)["axis_mm"] == pytest.approx(CFG.u_axis_band * 30.0)


def test_side_budget_fit_term_grows_when_a_plane_has_few_points():
    assert _side(n_back=5)["fit_mm"] > 2 * _side()["fit_mm"]


def test_combine_propagates_a_term_that_cannot_be_evaluated():
    assert math.isnan(unc.combine({"a": 1.0, "b": float("nan")})["u_mm"])
    assert unc.combine({"a": 3.0, "b": 4.0})["u_mm"] == pytest.approx(5.0)


def test_frames_uncertainty_adds_the_spread_of_several_frames():
    mean, u = unc.frames_uncertainty([100.0, 104.0], [1.0, 1.0])
    assert mean == pytest.approx(102.0)
    spread = np.std([100.0, 104.0], ddof=1) / math.sqrt(2)
    assert u == pytest.approx(math.sqrt(2.0 / 4 + spread**2))
    assert unc.frames_uncertainty([100.0], [1.5]) == (100.0, 1.5)
    assert math.isnan(unc.frames_uncertainty([float("nan")], [1.0])[0])
    med, u3 = unc.frames_uncertainty([100.0, 101.0, 130.0], [1.0, 1.0, 1.0])  # one frame gone wrong
    assert med == 101.0  # the median, not the mean (110.3)
    assert u3 == pytest.approx(math.sqrt(3.0 / 9 + (math.pi / 2) * np.var([100.0, 101.0, 130.0], ddof=1) / 3))


def test_fused_uncertainty_mean_rule_and_disagreement():
    agree = unc.fused_uncertainty("mean", front=(100.0, 2.0), side=(101.0, 2.0))
    assert agree["views_mm"] == pytest.approx(math.sqrt(8.0) / 2) and agree["disagreement_mm"] == 0.0
    apart = unc.fused_uncertainty("mean", front=(100.0, 1.0), side=(120.0, 1.0))
    assert apart["disagreement_mm"] == pytest.approx(math.sqrt(100.0 - 0.5))
    assert apart["u_mm"] > 9.0


def test_fused_uncertainty_takes_the_chosen_views_u():
    front = unc.fused_uncertainty("front", front=(100.0, 0.3), side=(float("nan"), float("nan")))
    side = unc.fused_uncertainty("side", front=(float("nan"), float("nan")), side=(95.0, 4.0))
    assert front["u_mm"] == pytest.approx(0.3) and side["u_mm"] == pytest.approx(4.0)
    with pytest.raises(ValueError, match="needs a finite diameter"):
        unc.fused_uncertainty("front", front=(float("nan"), 1.0), side=(95.0, 4.0))


def test_fuse_plant_carries_the_views_uncertainty():
    front = ViewMeasurement(plant_id="p", view="front", diameter_mm=200.0, diameter_u_mm=0.4)
    side = ViewMeasurement(plant_id="p", view="side", diameter_mm=196.0, diameter_u_mm=8.0, thickness_mm=30.0,
                           thickness_u_mm=1.2)
    plant = fuse_plant([front, side], fuse="front")
    assert plant.diameter_u_mm == pytest.approx(0.4)  # the views agree within their u
    assert plant.thickness_u_mm == pytest.approx(1.2)
    occluded = ViewMeasurement(plant_id="p", view="front", diameter_mm=150.0, diameter_u_mm=0.4)
    fallback = fuse_plant([occluded, side], fuse="front",  # side > 1.15 x front: the side's value and u
                          disagree_rule="larger")
    assert fallback.diameter_mm == 196.0 and fallback.diameter_u_mm >= 8.0


def test_measured_front_disc_truth_lies_within_two_u():
    view = measure_view(*front_head(r=100.0, noise=1.0), view="front")
    assert view.ok and 0 < view.diameter_u_mm < 5.0
    assert abs(view.diameter_mm - 200.0) <= 2 * view.diameter_u_mm
    assert set(view.geometry.budgets["diameter"]) == {"boundary_mm", "depth_mm", "fit_mm", "u_mm"}


def test_measured_side_band_states_thickness_and_diameter_uncertainty():
    view = measure_view(*side_head(t=30.0, noise=0.5), view="side")
    assert view.ok and np.isfinite(view.thickness_u_mm) and np.isfinite(view.diameter_u_mm)
    assert view.geometry.budgets["thickness"]["u_mm"] == view.thickness_u_mm
    assert abs(view.thickness_mm - 30.0) <= 2 * view.thickness_u_mm


def _plants(values, us):
    return pd.DataFrame({"plant_id": [f"p{i}" for i in range(len(values))], "diameter_mm": values,
                         "diameter_u_mm": us, "thickness_mm": np.nan, "thickness_u_mm": np.nan})


def test_uncertainty_coverage_counts_plants_within_k_u():
    plants = _plants([100.0, 110.0, 120.0, 130.0], [1.0, 1.0, 2.0, float("nan")])
    truth = pd.DataFrame({"plant_id": ["p0", "p1", "p2", "p3"], "diameter_mm": [100.9, 103.0, 124.0, 130.0],
                          "thickness_mm": [30.0] * 4})
    cov = uncertainty_coverage(plants, truth).set_index("trait")
    assert cov.loc["diameter", "n"] == 3 and cov.loc["diameter", "n_within"] == 2  # p1 is 7 u off
    assert cov.loc["diameter", "coverage"] == pytest.approx(2 / 3)
    assert cov.loc["diameter", "n_no_u"] == 1
    assert cov.loc["thickness", "n"] == 0 and math.isnan(cov.loc["thickness", "coverage"])
    k1 = uncertainty_coverage(plants, truth, k=1.0).set_index("trait")
    assert k1.loc["diameter", "n_within"] == 1


def test_uncertainty_coverage_of_too_small_u_is_zero():
    plants = _plants([100.0, 200.0], [0.01, 0.01])
    truth = pd.DataFrame({"plant_id": ["p0", "p1"], "diameter_mm": [101.0, 199.0], "thickness_mm": [1.0, 1.0]})
    assert uncertainty_coverage(plants, truth, traits=["diameter"])["coverage"].iloc[0] == 0.0


def test_uncertainty_coverage_rejects_a_missing_column_and_a_bad_k():
    truth = pd.DataFrame({"plant_id": ["p0"], "diameter_mm": [1.0], "thickness_mm": [1.0]})
    with pytest.raises(ValidationError, match="diameter_u_mm"):
        uncertainty_coverage(pd.DataFrame({"plant_id": ["p0"], "diameter_mm": [1.0]}), truth, traits=["diameter"])
    with pytest.raises(ValidationError, match="k must be > 0"):
        uncertainty_coverage(_plants([1.0], [1.0]), truth, k=0.0)
