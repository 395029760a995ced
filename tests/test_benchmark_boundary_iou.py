"""benchmarks/boundary_iou.py: the mask metrics that rank the edge models."""

import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))


def _band(top, bottom, h=60, w=80):
    m = np.zeros((h, w), bool)
    m[top:bottom, 10:70] = True
    return m


def test_boundary_iou_and_contour_distance_of_a_band_placed_too_low():
    from boundary_iou import view_metrics

    gt = _band(20, 40)
    same = view_metrics(gt, gt, 2)
    assert same == {"iou": 1.0, "boundary_iou": 1.0, "contour_px": 0.0}
    low = view_metrics(_band(23, 43), gt, 2)  # the same band 3 px lower
    assert low["iou"] == pytest.approx(17 / 23)
    # the boundary rings overlap along the flanks only: far below the mask IoU
    assert low["boundary_iou"] < 0.5 * low["iou"]
    assert 1.5 < low["contour_px"] < 3.0  # long edges 3 px apart, the short ones partly shared
    empty = view_metrics(np.zeros_like(gt), gt, 2)
    assert empty["iou"] == 0.0 and empty["boundary_iou"] == 0.0 and np.isnan(empty["contour_px"])


def test_spearman_is_one_for_the_same_order_and_minus_one_for_the_reverse():
    from boundary_iou import spearman

    a = pd.Series([1.0, 2.0, 3.0, 4.0])
    assert spearman(a, a * 10) == pytest.approx(1.0)
    assert spearman(a, -a) == pytest.approx(-1.0)
