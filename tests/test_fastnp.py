"""sunkit.cloud.fastnp: the same numbers as numpy's median and quantile."""

import numpy as np
import pytest

from sunkit.cloud.fastnp import cross3, median, quantile, quantile_rows


@pytest.mark.parametrize("n", [1, 2, 3, 4, 7, 10, 101, 1000])
def test_median_and_quantile_are_bit_identical_to_numpy(n):
    rng = np.random.default_rng(n)
    for _ in range(20):
        x = rng.normal(size=n) * rng.uniform(0.1, 500.0) + rng.uniform(-1e3, 1e3)
        assert median(x) == np.median(x)
        for q in (0.0, 0.005, 0.01, 0.03, 0.25, 0.5, 0.75, 0.97, 0.98, 0.995, 1.0):
            assert quantile(x, q) == np.quantile(x, q)
        assert np.array_equal(quantile(x, [0.005, 0.995]), np.quantile(x, [0.005, 0.995]))


def test_median_and_quantile_with_ties_and_integers():
    x = np.array([3, 1, 2, 2, 2, 5])
    assert median(x) == 2.0
    assert quantile(x, 0.9) == np.quantile(x, 0.9)
    assert np.isnan(median(np.array([])))
    with pytest.raises(ValueError, match="empty"):
        quantile(np.array([]), 0.5)


def test_inputs_are_not_modified():
    x = np.array([5.0, 1.0, 4.0, 2.0])
    median(x)
    quantile(x, [0.1, 0.9])
    assert x.tolist() == [5.0, 1.0, 4.0, 2.0]


@pytest.mark.parametrize("n", [1, 2, 3, 10, 101, 1500])
def test_quantile_rows_is_bit_identical_to_numpy_along_the_last_axis(n):
    rng = np.random.default_rng(n)
    x = rng.normal(size=(25, n)) * 40.0 + rng.uniform(-100, 100, size=(25, 1))
    for q in (0.0, 0.03, 0.5, 0.97, 1.0):
        assert np.array_equal(quantile_rows(x, q), np.quantile(x, q, axis=-1))
    with pytest.raises(ValueError, match="2-D"):
        quantile_rows(np.zeros(5), 0.5)


def test_cross3_equals_np_cross():
    rng = np.random.default_rng(1)
    for _ in range(20):
        a, b = rng.normal(size=(2, 3))
        np.testing.assert_allclose(cross3(a, b), np.cross(a, b), rtol=1e-12, atol=1e-12)
    assert cross3([1, 0, 0], [0, 1, 0]).tolist() == [0.0, 0.0, 1.0]
