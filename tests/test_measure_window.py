"""sunkit.measure.window: a view is measured in the window around its masks."""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_measure_helpers import front_head, side_head

from sunkit.io import Capture
from sunkit.measure import measure_view


def _embed(cap: Capture, masks: np.ndarray, left: int, top: int, right: int, bottom: int):
    """The same capture inside a larger image: zero depth around it, principal point moved with it."""
    from dataclasses import replace

    h, w = cap.depth.shape
    pad = ((top, bottom), (left, right))
    intr = replace(cap.intrinsics, width=w + left + right, height=h + top + bottom,
                   cx=cap.intrinsics.cx + left, cy=cap.intrinsics.cy + top)
    big = Capture(np.pad(cap.color, (*pad, (0, 0))), np.pad(cap.depth, pad), intr, plant_id=cap.plant_id)
    return big, np.pad(masks, ((0, 0), *pad))


@pytest.mark.parametrize("view", ["front", "side"])
@pytest.mark.parametrize("with_polygons", [False, True])
def test_measure_view_is_unchanged_by_image_margins(view, with_polygons):
    """measure_view works in the window around the regions: margins of empty image around the same
    pixels (principal point moved with them) give the same numbers, from masks or from polygons."""
    from sunkit.io import LabelInstance, polygons_from_mask

    cap, masks = front_head(noise=0.5) if view == "front" else side_head(noise=0.5)
    big, big_masks = _embed(cap, masks, 37, 11, 90, 64)

    def polys(m):
        if not with_polygons:
            return None
        return [LabelInstance(c, p) for c in (0, 1) for p in polygons_from_mask(m[c])]

    a = measure_view(cap, masks, view=view, polygons=polys(masks))
    b = measure_view(big, big_masks, view=view, polygons=polys(big_masks))
    assert a.status == b.status == "ok"
    for name in ("diameter_mm", "thickness_mm", "tilt_camera_deg", "n_points", "fill_fraction"):
        va, vb = getattr(a, name), getattr(b, name)
        assert (math.isnan(va) and math.isnan(vb)) or va == pytest.approx(vb, rel=1e-9, abs=1e-9), name
    assert a.flags == b.flags


def test_mask_box_and_window():
    from sunkit.measure.window import mask_box, mask_window

    m = np.zeros((2, 20, 30), bool)
    assert mask_box(m) is None and mask_window(m, 3) == (0, 20, 0, 30)
    m[0, 5:8, 10:12] = True
    m[1, 9, 20] = True
    assert mask_box(m) == (5, 10, 10, 21)
    assert mask_window(m, 3) == (2, 13, 7, 24) == mask_window(m, 3, mask_box(m))
    assert mask_window(m, 100) == (0, 20, 0, 30)  # clipped to the image


def test_view_window_depth_from_a_larger_converted_window_is_the_same():
    # the one depth-to-mm conversion of measure_view: a slice of a larger window gives the same array
    from sunkit.measure import MeasureConfig
    from sunkit.measure.window import ViewWindow, mask_window, window_pad_px

    cap, masks = side_head()
    cfg = MeasureConfig()
    mine = ViewWindow(cap, masks, "side", cfg, None)
    wy0, wy1, wx0, wx1 = mask_window(masks, window_pad_px(cfg) + 5)
    depth_mm = cap.depth[wy0:wy1, wx0:wx1].astype(np.float64) * cap.intrinsics.mm_per_unit
    given = ViewWindow(cap, masks, "side", cfg, None, depth_mm=depth_mm, depth_origin=(wx0, wy0))
    assert given.origin == mine.origin and given.depth.flags.c_contiguous
    np.testing.assert_array_equal(given.depth, mine.depth)
