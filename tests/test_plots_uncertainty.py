"""sunkit.plots.plot_uncertainty: values with ±k·u bars and the share of references inside them."""

import numpy as np
import pytest

from sunkit.plots import plot_uncertainty


def test_bars_are_k_u_and_the_title_counts_references_inside():
    fig = plot_uncertainty(["1", "2", "3", "4"], [100.0, 200.0, np.nan, 150.0], [1.0, 2.0, 1.0, 0.5],
                           [101.5, 210.0, 99.0, 150.2], trait="diameter")
    pred, ref = fig.data
    assert list(pred.x) == ["1", "2", "4"]  # the NaN value is left out
    np.testing.assert_allclose(pred.error_y.array, [2.0, 4.0, 1.0])
    assert list(ref.y) == [101.5, 210.0, 150.2]
    assert "within ± 2u for 67% of 3 plants" in fig.layout.title.text  # 210 lies outside 200 ± 4
    assert fig.layout.height == 480


def test_without_reference_and_mismatched_lengths():
    fig = plot_uncertainty(["a"], [30.0], [1.5], trait="thickness", k=1)
    assert len(fig.data) == 1 and "within" not in fig.layout.title.text
    with pytest.raises(ValueError, match="2 ids, 1 values"):
        plot_uncertainty(["a", "b"], [1.0], [0.1])
