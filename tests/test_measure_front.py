"""sunkit.measure.front: the disc diameter of analytic front views (rotation, translation, noise, occluders)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_measure_helpers import front_head, occluded_front, rotation

from sunkit.errors import ValidationError
from sunkit.measure import MeasureConfig, measure_view


def test_measure_view_front_disc_200mm_within_half_percent():
    cap, masks = front_head()
    vm = measure_view(cap, masks, view="front")
    assert vm.status == "ok" and vm.flags == ""
    assert vm.diameter_mm == pytest.approx(200.0, rel=0.005)
    assert math.isnan(vm.thickness_mm)
    assert vm.tilt_camera_deg == pytest.approx(0.0, abs=0.5)


def test_measure_view_front_rotated_disc_keeps_diameter():
    for ang, ax in ((25.0, [1, 0, 0]), (-20.0, [0, 1, 0]), (15.0, [1, 1, 0])):
        axis = rotation(ax, ang) @ np.array([0.0, 0.0, -1.0])
        cap, masks = front_head(axis=axis)
        vm = measure_view(cap, masks, view="front")
        assert vm.diameter_mm == pytest.approx(200.0, rel=0.006), ang
        assert vm.tilt_camera_deg == pytest.approx(abs(ang), abs=1.0)


def test_measure_view_front_translation_invariant():
    d = [measure_view(*front_head(center=c), view="front").diameter_mm for c in ((0, 0, 600), (60, -40, 650), (-50, 30, 700))]
    assert np.ptp(d) < 1.5


def test_measure_view_front_noise_robust():
    vm = measure_view(*front_head(noise=2.0, seed=3), view="front")
    assert vm.diameter_mm == pytest.approx(200.0, rel=0.01)


def test_measure_view_accepts_polygons():
    from sunkit.io import LabelInstance, polygons_from_mask

    cap, masks = front_head()
    inst = [LabelInstance(0, p) for p in polygons_from_mask(masks[0])]
    vm = measure_view(cap, masks, view="front", polygons=inst)
    assert vm.diameter_mm == pytest.approx(200.0, rel=0.005)


def test_front_view_hidden_by_a_leaf_is_flagged_and_measured_from_its_visible_arc():
    cap, masks = occluded_front(400)
    vm = measure_view(cap, masks, view="front")
    assert vm.status == "ok" and "outline_occluded" in vm.flags.split(";")
    assert abs(vm.diameter_mm - 200.0) < 1.0  # the leaf's edge is left out of the ellipse fit
    assert 0.5 < vm.outline_visible_arc < 0.95
    clear = measure_view(*occluded_front(0), view="front")  # a leaf with no depth: cannot be told from a sky
    assert "outline_occluded" not in clear.flags.split(";")
    assert abs(clear.diameter_mm - 200.0) > 2.0  # so its edge stays in the fit, and reads short
    with pytest.raises(ValidationError, match="max_hidden_outline"):
        MeasureConfig(max_hidden_outline=0.0)
