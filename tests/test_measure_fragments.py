"""sunkit.measure.fragments: stray mask fragments at another depth are dropped."""

from __future__ import annotations

import numpy as np
import pytest
from test_measure_helpers import front_head, with_blob

from sunkit.errors import ValidationError
from sunkit.measure import MeasureConfig


def test_drop_stray_fragments_keeps_fragments_at_the_head_depth():
    from sunkit.measure import drop_stray_fragments

    cap, masks = front_head()
    # a separate fragment at the disc's own depth (a piece cut off by a petal) stays
    near_cap, near_masks = with_blob(cap, masks, slice(110, 125), slice(20, 35), int(cap.depth[masks[0]].mean()))
    out, _, n = drop_stray_fragments(near_masks, near_cap.depth, near_cap.intrinsics.fx,
                                     mm_per_unit=near_cap.intrinsics.mm_per_unit)
    assert n == 0 and out is near_masks
    far_cap, far_masks = with_blob(cap, masks, slice(110, 125), slice(20, 35), 3000)
    out, _, n = drop_stray_fragments(far_masks, far_cap.depth, far_cap.intrinsics.fx,
                                     mm_per_unit=far_cap.intrinsics.mm_per_unit)
    assert n == 1 and np.array_equal(out, masks) and far_masks[0, 115, 25]  # the input is not modified
    with pytest.raises(ValidationError, match="stray_margin"):
        MeasureConfig(stray_margin=-1)


def test_drop_stray_fragments_in_a_window_matches_the_whole_image():
    from sunkit.io import LabelInstance, polygons_from_mask
    from sunkit.measure import drop_stray_fragments
    from sunkit.measure.window import mask_window

    cap, masks = front_head()
    far_cap, far_masks = with_blob(cap, masks, slice(110, 125), slice(20, 35), 3000)
    polys = [LabelInstance(c, p) for c in (0, 1) for p in polygons_from_mask(far_masks[c])]
    kw = dict(mm_per_unit=far_cap.intrinsics.mm_per_unit)
    full, full_polys, n_full = drop_stray_fragments(far_masks, far_cap.depth, far_cap.intrinsics.fx, polys, **kw)
    y0, y1, x0, x1 = mask_window(far_masks, 1)
    h, w = far_masks.shape[1:]
    assert (y1 - y0) * (x1 - x0) < h * w  # a real window
    win, win_polys, n_win = drop_stray_fragments(
        far_masks[:, y0:y1, x0:x1], far_cap.depth[y0:y1, x0:x1], far_cap.intrinsics.fx, polys,
        image_size=(w, h), origin=(x0, y0), **kw,
    )
    assert n_win == n_full == 1
    assert np.array_equal(win, full[:, y0:y1, x0:x1])
    assert len(win_polys) == len(full_polys) == len(polys) - 1


def test_a_fragment_without_depth_is_dropped_for_model_masks_only():
    from sunkit.measure import drop_stray_fragments, measure_view

    cap, masks = front_head()
    # a speck with no depth at all beside the disc (a model's false positive on the sky)
    sky_cap, sky_masks = with_blob(cap, masks, slice(110, 125), slice(20, 35), 0)
    kw = dict(mm_per_unit=sky_cap.intrinsics.mm_per_unit)
    out, _, n = drop_stray_fragments(sky_masks, sky_cap.depth, sky_cap.intrinsics.fx, **kw)
    assert n == 0 and out is sky_masks  # without drop_no_depth it has no depth to judge, and stays
    out, _, n = drop_stray_fragments(sky_masks, sky_cap.depth, sky_cap.intrinsics.fx, drop_no_depth=True, **kw)
    assert n == 1 and np.array_equal(out, masks)
    assert MeasureConfig().stray_drop_no_depth and not MeasureConfig.for_masks("labels").stray_drop_no_depth
    clean = measure_view(cap, masks, view="front")
    model = measure_view(sky_cap, sky_masks, view="front")  # the class defaults: a model's masks
    assert "stray_fragments_dropped" in model.flags
    assert model.diameter_mm == pytest.approx(clean.diameter_mm, rel=1e-6)
    labels = measure_view(sky_cap, sky_masks, view="front", config=MeasureConfig.for_masks("labels"))
    assert "stray_fragments_dropped" not in labels.flags
    assert labels.diameter_mm > 1.1 * clean.diameter_mm  # what the speck does to the outline when kept
