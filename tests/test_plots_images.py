"""sunkit.plots images: mask overlays and depth."""

import numpy as np
import pytest

from sunkit.errors import ValidationError
from sunkit.plots import overlay_masks, plot_depth, plot_image, plot_mask_overlay


def test_overlay_masks_outlines_leave_the_inside_visible():
    img = np.full((40, 40, 3), 100, np.uint8)
    masks = np.zeros((2, 40, 40), bool)
    masks[0, 10:30, 10:30] = True
    out = overlay_masks(img, masks, thickness_px=1, colors=[(0, 200, 255), (255, 0, 200)], halo=False)
    assert out[10, 20].tolist() == [0, 200, 255]  # the boundary is drawn in the class colour
    assert out[20, 20].tolist() == [100, 100, 100]  # the inside is the image, not a fill
    assert out[2, 2].tolist() == [100, 100, 100]  # so is the outside


def test_overlay_masks_edge_drawn_on_top_in_its_own_colour():
    img = np.zeros((40, 40, 3), np.uint8)
    masks = np.zeros((2, 40, 40), bool)
    masks[0, 10:30, 10:30] = True
    masks[1, 10:30, 10:14] = True  # shares the surface's left boundary
    out = overlay_masks(img, masks, thickness_px=1, colors=[(0, 200, 255), (255, 0, 200)], halo=False)
    assert out[20, 10].tolist() == [255, 0, 200] and out[20, 29].tolist() == [0, 200, 255]


def test_overlay_masks_fill_alpha_tints_inside():
    img = np.zeros((4, 5, 3), np.uint8)
    masks = np.zeros((2, 4, 5), bool)
    masks[0, 1, 1] = True
    out = overlay_masks(img, masks, fill_alpha=1.0, thickness_px=1, colors=[(10, 20, 30), (0, 0, 0)], halo=False)
    assert out[1, 1].tolist() == [10, 20, 30] and not out[3, 4].any()


def test_overlay_masks_shape_mismatch_raises():
    with pytest.raises(ValidationError, match="masks"):
        overlay_masks(np.zeros((4, 5, 3), np.uint8), np.zeros((2, 5, 4), bool))


def test_plot_mask_overlay_legend_names_areas():
    img = np.full((8, 8, 3), 100, np.uint8)
    masks = np.zeros((2, 8, 8), bool)
    masks[0, :2, :2] = True
    fig = plot_mask_overlay(img, masks)
    assert [t.name for t in fig.data[1:]] == ["disc_surface (4 px)", "disc_edge (0 px)"]


def test_plot_depth_blank_where_unmeasured():
    d = np.array([[500.0, 0.0], [np.nan, 510.0]])
    z = np.asarray(plot_depth(d).data[0].z, dtype=float)
    assert np.isnan(z[0, 1]) and np.isnan(z[1, 0]) and z[1, 1] == 510.0


def test_plot_image_rejects_float_image():
    with pytest.raises(ValidationError, match="uint8"):
        plot_image(np.zeros((4, 4, 3)))


def test_plot_depth_downsamples_long_side():
    fig = plot_depth(np.full((300, 1000), 500.0), max_side_px=250)
    assert np.asarray(fig.data[0].z).shape == (75, 250) and fig.data[0].x[1] == 4


def test_plot_mask_overlay_embeds_png():
    fig = plot_mask_overlay(np.zeros((6, 6, 3), np.uint8), np.zeros((2, 6, 6), bool))
    assert fig.data[0].source.startswith("data:image/png;base64,")
