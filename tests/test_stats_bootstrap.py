"""sunkit.stats.bootstrap: seeded percentile intervals."""

import numpy as np
import pytest

from sunkit.errors import ValidationError
from sunkit.stats import bootstrap_ci, bootstrap_metrics, rmse


@pytest.fixture
def pairs():
    rng = np.random.default_rng(11)
    m = rng.uniform(20.0, 50.0, 80)
    return m, m + rng.normal(0.0, 1.0, 80)


def test_bootstrap_ci_same_seed_same_interval(pairs):
    a = bootstrap_ci(*pairs, metric="rmse", n_boot=300, seed=5)
    b = bootstrap_ci(*pairs, metric="rmse", n_boot=300, seed=5)
    assert a == b


def test_bootstrap_ci_contains_estimate(pairs):
    ci = bootstrap_ci(*pairs, metric="mae", n_boot=500, seed=0)
    assert ci.low < ci.estimate < ci.high


def test_bootstrap_ci_matches_explicit_loop(pairs):
    m, p = pairs
    ci = bootstrap_ci(m, p, metric="rmse", n_boot=200, level=0.9, seed=3)
    idx = np.random.default_rng(3).integers(0, m.size, size=(200, m.size))
    vals = [rmse(m[i], p[i]) for i in idx]
    assert (ci.low, ci.high) == pytest.approx(tuple(np.quantile(vals, [0.05, 0.95])), rel=1e-12)


def test_bootstrap_ci_callable_metric(pairs):
    def median_abs_error(m, p):
        return float(np.median(np.abs(p - m)))

    ci = bootstrap_ci(*pairs, metric=median_abs_error, n_boot=100, seed=0)
    assert ci.metric == "median_abs_error" and ci.low <= ci.estimate <= ci.high


def test_bootstrap_metrics_constant_reference_r2_is_nan():
    res = bootstrap_metrics([3.0, 3.0, 3.0], [2.0, 3.0, 4.0], metrics=["r2"], n_boot=50)
    assert np.isnan(res["r2"].low) and np.isnan(res["r2"].high)


def test_bootstrap_metrics_bad_level_raises(pairs):
    with pytest.raises(ValidationError, match="level"):
        bootstrap_metrics(*pairs, level=95)


def test_bootstrap_metrics_unknown_metric_raises(pairs):
    with pytest.raises(ValidationError, match="metric"):
        bootstrap_metrics(*pairs, metrics=["auc"])
