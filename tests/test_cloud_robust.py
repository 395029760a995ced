"""sunkit.cloud.robust: the MAD scales and Tukey's biweight."""

import numpy as np
import pytest

from sunkit.cloud.robust import robust_scale, robust_scale_about_zero, tukey_weights


def test_robust_scale_is_the_normal_sigma_and_ignores_outliers():
    rng = np.random.default_rng(0)
    r = rng.normal(5.0, 2.0, 20000)
    r[:200] = 1e6  # 1 % gross outliers
    assert robust_scale(r) == pytest.approx(2.0, rel=0.05)
    assert robust_scale(np.array([])) == 0.0


def test_robust_scale_about_zero_measures_from_zero_not_the_median():
    r = np.array([9.0, 10.0, 11.0])
    assert robust_scale_about_zero(r) == pytest.approx(1.4826 * 10.0)
    assert robust_scale(r) == pytest.approx(1.4826 * 1.0)
    assert robust_scale_about_zero(np.array([])) == 0.0


def test_tukey_weights_one_at_zero_zero_beyond_the_cutoff():
    w = tukey_weights(np.array([0.0, 0.5, -0.5, 1.0, -2.0]), 1.0)
    np.testing.assert_allclose(w, [1.0, 0.5625, 0.5625, 0.0, 0.0])
