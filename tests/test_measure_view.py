"""sunkit.measure.view: measure_view's failures, flags and argument checks."""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_measure_helpers import front_head, with_blob

from sunkit.errors import ValidationError
from sunkit.io import Capture
from sunkit.measure import MeasureConfig, measure_view


def test_measure_view_empty_mask_fails_with_reason():
    cap, masks = front_head()
    vm = measure_view(cap, np.zeros_like(masks), view="front")
    assert vm.status == "failed" and "empty" in vm.error
    assert math.isnan(vm.diameter_mm)


def test_measure_view_zero_depth_in_mask_fails_with_reason():
    cap, masks = front_head()
    depth = cap.depth.copy()
    depth[masks[0]] = 0
    vm = measure_view(Capture(cap.color, depth, cap.intrinsics), masks, view="front")
    assert vm.status == "failed" and "valid depth points" in vm.error
    assert "too_few_points" in vm.flags and "low_depth_fill" in vm.flags


def test_measure_view_nan_like_garbage_depth_never_crashes():
    cap, masks = front_head()
    rng = np.random.default_rng(7)
    depth = rng.integers(0, 65535, cap.depth.shape).astype(np.uint16)
    vm = measure_view(Capture(cap.color, depth, cap.intrinsics), masks, view="front")
    assert vm.status in ("ok", "failed")


def test_measure_view_flags_border_and_keeps_diameter():
    cap, masks = front_head(center=(0.0, 0.0, 230.0))  # a 200 mm disc at 0.23 m is cut by the frame
    vm = measure_view(cap, masks, view="front")
    assert "mask_touches_border" in vm.flags
    assert vm.diameter_mm == pytest.approx(200.0, rel=0.01)  # the cut-off outline is not used


def test_measure_view_implausible_size_fails_with_value_in_error():
    vm = measure_view(*front_head(r=20.0, center=(0.0, 0.0, 300.0)), view="front")
    assert vm.status == "failed" and "implausible_diameter" in vm.flags
    assert "diameter 40." in vm.error and math.isnan(vm.diameter_mm)


def test_measure_view_bad_arguments_raise_validation_error():
    cap, masks = front_head()
    with pytest.raises(ValidationError, match="view"):
        measure_view(cap, masks, view="top")
    with pytest.raises(ValidationError, match="masks must have shape"):
        measure_view(cap, masks[0], view="front")


def test_measure_view_drops_a_stray_fragment_on_the_background():
    from sunkit.io import LabelInstance, polygons_from_mask

    cap, masks = front_head()
    clean = measure_view(cap, masks, view="front")
    # a model's stray blob beside the disc, on a background 3 m away
    bad_cap, bad_masks = with_blob(cap, masks, slice(110, 125), slice(20, 35), 3000)
    assert "stray_fragments_dropped" not in clean.flags
    for use_polygons in (False, True):
        polys = [LabelInstance(c, p) for c in (0, 1) for p in polygons_from_mask(bad_masks[c])] if use_polygons else None
        ref = [LabelInstance(c, p) for c in (0, 1) for p in polygons_from_mask(masks[c])] if use_polygons else None
        vm = measure_view(bad_cap, bad_masks, view="front", polygons=polys)
        assert "stray_fragments_dropped" in vm.flags
        assert vm.diameter_mm == pytest.approx(measure_view(cap, masks, view="front", polygons=ref).diameter_mm, rel=1e-6)
    # what the blob does when it is kept: neither the fragment test nor the depth split removes it
    kept = measure_view(bad_cap, bad_masks, view="front", config=MeasureConfig(stray_margin=0, depth_split_margin_mm=0))
    assert kept.diameter_mm > 1.2 * clean.diameter_mm
    # without the fragment test, the depth split removes it (2.8 % of the mask: more than its 1 %)
    split = measure_view(bad_cap, bad_masks, view="front", config=MeasureConfig(stray_margin=0))
    assert "mask_depth_split" in split.flags
    assert split.diameter_mm == pytest.approx(clean.diameter_mm, rel=1e-3)
