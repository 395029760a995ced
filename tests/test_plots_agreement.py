"""sunkit.plots agreement figures: the traces and encodings the paper's figures show."""

import numpy as np
import plotly.graph_objects as go
import pytest

from sunkit.errors import ValidationError
from sunkit.plots import (
    MEASURED_COLOR,
    NEGATIVE_COLOR,
    POSITIVE_COLOR,
    PREDICTED_COLOR,
    plot_along_id,
    plot_bland_altman,
    plot_interval_errors,
    plot_predicted_vs_measured,
    plot_residuals_3d,
)

IDS = ["P1", "P2", "P3", "P4", "P5"]
MEAS = np.array([160.0, 180.0, 200.0, 230.0, 210.0])
PRED = np.array([158.0, 183.0, 200.0, 226.0, np.nan])


def test_plot_along_id_dual_axes_colors():
    fig = plot_along_id(IDS, MEAS, PRED)
    predicted, measured = fig.data
    assert (measured.name, measured.yaxis, measured.line.color) == ("measured", "y2", MEASURED_COLOR)
    assert (predicted.name, predicted.yaxis, predicted.line.color) == ("predicted", "y", PREDICTED_COLOR)
    assert (fig.layout.yaxis2.side, fig.layout.yaxis.side) == ("left", "right")  # measured left, as the paper


def test_plot_along_id_measured_drawn_on_top_with_distinct_markers():
    # plotly draws the overlaying axis's traces above the base axis's
    fig = plot_along_id(IDS, MEAS, PRED)
    predicted, measured = fig.data
    assert fig.layout[f"yaxis{measured.yaxis[1:]}"].overlaying == predicted.yaxis
    assert measured.marker.symbol != predicted.marker.symbol


def test_plot_along_id_shared_range_by_default():
    fig = plot_along_id(IDS, MEAS, PRED)
    assert fig.layout.yaxis.range == fig.layout.yaxis2.range


def test_plot_along_id_drops_nan_and_says_so():
    fig = plot_along_id(IDS, MEAS, PRED)
    assert list(fig.data[0].x) == IDS[:4] and "1 plant(s)" in fig.layout.title.text


def test_plot_residuals_3d_axes_and_colours():
    fig = plot_residuals_3d(IDS, MEAS, PRED)
    traces = {t.name: t for t in fig.data}
    pos = traces["residual > 0 (under-estimate)"]
    neg = traces["residual < 0 (over-estimate)"]
    zero = traces["residual = 0"]
    # x predicted, y measured, z = measured - predicted
    assert list(pos.customdata) == ["P1", "P4"] and list(pos.z) == [2.0, 4.0] and list(pos.x) == [158.0, 226.0]
    assert list(neg.customdata) == ["P2"] and list(neg.y) == [180.0] and list(neg.z) == [-3.0]
    assert list(zero.customdata) == ["P3"]
    assert (pos.marker.color, neg.marker.color) == (POSITIVE_COLOR, NEGATIVE_COLOR)


def test_plot_residuals_3d_zero_plane_is_z0_surface():
    plane = plot_residuals_3d(IDS, MEAS, PRED).data[0]
    assert isinstance(plane, go.Surface) and np.all(np.asarray(plane.z) == 0.0)


def test_plot_residuals_3d_hover_names_plant():
    fig = plot_residuals_3d(IDS, MEAS, PRED)
    assert all("%{customdata}" in t.hovertemplate for t in fig.data if t.name.startswith("residual"))


def test_plot_predicted_vs_measured_identity_line():
    fig = plot_predicted_vs_measured(IDS, MEAS, PRED)
    line = [t for t in fig.data if t.name == "1:1"][0]
    assert list(line.x) == list(line.y)


def test_plot_predicted_vs_measured_one_trace_per_interval():
    labels = ["<170", "170-220", "170-220", ">220", "170-220"]
    fig = plot_predicted_vs_measured(IDS, MEAS, PRED, intervals=labels)
    assert [t.name for t in fig.data] == ["<170", "170-220", ">220", "1:1"]


def test_plot_predicted_vs_measured_bad_intervals_shape_raises():
    with pytest.raises(ValidationError, match="intervals"):
        plot_predicted_vs_measured(IDS, MEAS, PRED, intervals=["a"])


def test_plot_bland_altman_difference_and_lines():
    fig = plot_bland_altman(IDS, MEAS, PRED)
    diffs = np.array([-2.0, 3.0, 0.0, -4.0])
    assert np.allclose(fig.data[0].y, diffs)
    ys = sorted(s.y0 for s in fig.layout.shapes)
    sd = diffs.std(ddof=1)
    assert ys == pytest.approx(sorted([diffs.mean(), diffs.mean() - 1.96 * sd, diffs.mean() + 1.96 * sd, 0.0]))


def test_plot_interval_errors_one_box_per_interval_in_order():
    fig = plot_interval_errors(IDS, PRED - MEAS, ["a", "b", "b", "c", "b"], order=["a", "b", "c", "d"])
    assert [t.name for t in fig.data] == ["a", "b", "c", "d"] and len(fig.data[1].y) == 2


def test_plot_shape_mismatch_raises():
    with pytest.raises(ValidationError, match="one length"):
        plot_along_id(IDS[:2], MEAS, PRED)


def test_plot_residuals_3d_camera_across_the_diagonal_with_height():
    fig = plot_residuals_3d(IDS, MEAS, PRED)
    eye = fig.layout.scene.camera.eye
    assert eye.x == pytest.approx(-eye.y) and abs(eye.x) > 1.0  # across x = y, not along it
    assert fig.layout.height == 600


def test_order_intervals_by_size_not_alphabet():
    from sunkit.plots import order_intervals

    assert order_intervals([">220", "170-220", "<170", ">220", ""]) == ["<170", "170-220", ">220"]
    assert order_intervals(["28-40", "small", "<28"]) == ["<28", "28-40", "small"]
