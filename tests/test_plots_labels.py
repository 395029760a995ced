"""sunkit.plots labels: label polygons over a capture, and the three-panel preview figure."""

import numpy as np
import pytest
from test_measure_helpers import intrinsics, render_head

from sunkit.io import LabelInstance, polygons_from_mask, write_labels
from sunkit.plots import overlay_labels, plot_capture_preview


@pytest.fixture(scope="module")
def capture_and_labels():
    cap, masks = render_head(intrinsics(96, 72, 90.0), center=np.array([0.0, 0.0, 600.0]),
                             axis=np.array([0.0, 0.3, -1.0]), radius_mm=100.0, thickness_mm=30.0)
    labels = [LabelInstance(c, p) for c in (0, 1) for p in polygons_from_mask(masks[c])]
    return cap, labels


@pytest.mark.parametrize("from_file", [False, True])
def test_plot_capture_preview_returns_three_panels(capture_and_labels, tmp_path, from_file):
    cap, labels = capture_and_labels
    if from_file:
        write_labels(tmp_path / "labels.txt", labels)
        labels = tmp_path / "labels.txt"
    fig = plot_capture_preview(cap, labels)
    assert len(fig.data) == 3


def test_overlay_labels_tints_only_labelled_pixels(capture_and_labels):
    cap, labels = capture_and_labels
    color = np.zeros_like(cap.color)
    out = overlay_labels(color, labels)
    assert out.shape == color.shape and out.dtype == np.uint8
    assert out.any() and not out[0, 0].any()  # a corner of the background stays black
    assert np.array_equal(overlay_labels(color, []), color)
