"""sunkit.stats.agreement: hand-computed cases and scikit-learn agreement."""

import hypothesis.strategies as st
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis.extra.numpy import arrays
from sklearn import metrics as skm

from sunkit.errors import ValidationError
from sunkit.stats import METRICS, agreement_metrics, bias, bland_altman, ccc, mae, mape, r2, rmse


@pytest.fixture
def pairs():
    rng = np.random.default_rng(7)
    m = rng.uniform(140.0, 250.0, 60)
    p = m + rng.normal(1.5, 4.0, 60)
    return m, p


def test_r2_hand_computed():
    # ss_res = 0 + 0 + 1, ss_tot = 1 + 0 + 1
    assert r2([1.0, 2.0, 3.0], [1.0, 2.0, 4.0]) == pytest.approx(0.5)


def test_r2_matches_sklearn(pairs):
    m, p = pairs
    assert r2(m, p) == pytest.approx(skm.r2_score(m, p), rel=1e-12)


def test_r2_negative_for_worse_than_mean():
    assert r2([1.0, 2.0, 3.0], [3.0, 2.0, 1.0]) == pytest.approx(-3.0)


def test_r2_constant_reference_is_nan():
    assert np.isnan(r2([5.0, 5.0, 5.0], [4.0, 5.0, 6.0]))


def test_r2_single_pair_is_nan():
    assert np.isnan(r2([5.0], [4.0]))


def test_mae_matches_sklearn(pairs):
    m, p = pairs
    assert mae(m, p) == pytest.approx(skm.mean_absolute_error(m, p), rel=1e-12)


def test_rmse_matches_sklearn(pairs):
    m, p = pairs
    assert rmse(m, p) == pytest.approx(skm.root_mean_squared_error(m, p), rel=1e-12)


def test_mape_is_percent_of_sklearn(pairs):
    m, p = pairs
    assert mape(m, p) == pytest.approx(100.0 * skm.mean_absolute_percentage_error(m, p), rel=1e-12)


def test_mape_hand_computed():
    assert mape([100.0, 200.0], [110.0, 190.0]) == pytest.approx(7.5)


def test_mape_zero_reference_is_nan():
    assert np.isnan(mape([0.0, 10.0], [1.0, 10.0]))


def test_bias_sign_is_predicted_minus_measured():
    assert bias([10.0, 20.0], [12.0, 24.0]) == pytest.approx(3.0)


def test_ccc_perfect_agreement_is_one():
    assert ccc([1.0, 2.0, 5.0], [1.0, 2.0, 5.0]) == pytest.approx(1.0)


def test_ccc_penalises_offset_unlike_pearson():
    m = np.array([1.0, 2.0, 3.0, 4.0])
    # Pearson r = 1; population var 1.25 each, covariance 1.25, offset 1:
    # ccc = 2 * 1.25 / (1.25 + 1.25 + 1) = 2.5 / 3.5
    assert ccc(m, m + 1.0) == pytest.approx(2.5 / 3.5)


def test_ccc_equals_pearson_times_bias_correction(pairs):
    m, p = pairs
    r = np.corrcoef(m, p)[0, 1]
    sm, sp = m.std(), p.std()
    cb = 2.0 / (sp / sm + sm / sp + (m.mean() - p.mean()) ** 2 / (sm * sp))
    assert ccc(m, p) == pytest.approx(r * cb, rel=1e-10)


def test_bland_altman_hand_computed():
    ba = bland_altman([10.0, 20.0, 30.0], [11.0, 21.0, 34.0])
    d = np.array([1.0, 1.0, 4.0])
    sd = d.std(ddof=1)
    assert (ba.n, ba.bias_mm, ba.sd_mm, ba.loa_low_mm, ba.loa_high_mm) == pytest.approx(
        (3, 2.0, sd, 2.0 - 1.96 * sd, 2.0 + 1.96 * sd)
    )


def test_bland_altman_to_dict_has_fields():
    assert set(bland_altman([1.0, 2.0], [1.5, 2.5]).to_dict()) == {
        "n", "bias_mm", "sd_mm", "loa_low_mm", "loa_high_mm"
    }


def test_metrics_drop_nan_pairs():
    m = [10.0, 20.0, np.nan, 40.0]
    p = [11.0, np.nan, 30.0, 42.0]
    assert mae(m, p) == pytest.approx(1.5)


def test_agreement_metrics_empty_gives_nan_and_zero_n():
    row = agreement_metrics([], [])
    assert row["n"] == 0 and all(np.isnan(v) for k, v in row.items() if k != "n")


def test_metrics_length_mismatch_raises():
    with pytest.raises(ValidationError, match="same length"):
        rmse([1.0, 2.0], [1.0])


def test_metrics_infinite_raises():
    with pytest.raises(ValidationError, match="infinite"):
        mae([1.0, np.inf], [1.0, 2.0])


def test_kernels_vectorised_match_scalar(pairs):
    m, p = pairs
    idx = np.random.default_rng(0).integers(0, m.size, size=(5, m.size))
    for name, kernel in METRICS.items():
        batched = kernel(m[idx], p[idx])
        single = [kernel(m[i], p[i]) for i in idx]
        np.testing.assert_allclose(batched, single, rtol=1e-12, err_msg=name)


@settings(max_examples=40, deadline=None)
@given(
    arrays(np.float64, st.integers(2, 30), elements=st.floats(10.0, 400.0)),
    st.floats(-20.0, 20.0),
    st.integers(0, 2**31 - 1),
)
def test_metrics_match_sklearn_on_random_pairs(measured, offset, seed):
    predicted = measured + offset + np.random.default_rng(seed).normal(0.0, 5.0, measured.size)
    assert mae(measured, predicted) == pytest.approx(skm.mean_absolute_error(measured, predicted), rel=1e-9)
    assert rmse(measured, predicted) == pytest.approx(skm.root_mean_squared_error(measured, predicted), rel=1e-9)
    assert mape(measured, predicted) == pytest.approx(
        100 * skm.mean_absolute_percentage_error(measured, predicted), rel=1e-9
    )
    if np.ptp(measured) > 1.0:  # a well-conditioned total sum of squares
        assert r2(measured, predicted) == pytest.approx(skm.r2_score(measured, predicted), rel=1e-7, abs=1e-9)
