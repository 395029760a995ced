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
