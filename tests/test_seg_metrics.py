"""Metrics against hand-computed cases (COCO-style AP, 101-point interpolation)."""

import numpy as np
import pytest

from sunkit.seg.metrics import (
    IOU_THRESHOLDS,
    MetricAccumulator,
    ap_per_class,
    box_iou,
    compute_ap,
    mask_iou,
    match_predictions,
    smooth,
)


def test_box_iou_overlapping_squares():
    # [0,0,2,2] and [1,1,3,3]: intersection 1, union 4 + 4 - 1 = 7
    iou = box_iou(np.array([[0, 0, 2, 2]]), np.array([[1, 1, 3, 3], [5, 5, 6, 6]]))
    np.testing.assert_allclose(iou, [[1 / 7, 0.0]], atol=1e-6)


def test_mask_iou_counts_pixels():
    g = np.zeros((1, 4, 4), bool)
    g[0, :2, :] = True  # 8 px
    p = np.zeros((2, 4, 4), bool)
    p[0, :, :2] = True  # 8 px, 4 shared
    p[1] = g[0]
    np.testing.assert_allclose(mask_iou(g, p), [[4 / 12, 1.0]], atol=1e-6)


def test_match_predictions_iou_thresholds_independent():
    # IoU 0.62 is a TP at 0.50, 0.55, 0.60 and not above
    correct = match_predictions(np.array([0]), np.array([0]), np.array([[0.62]]))
    np.testing.assert_array_equal(correct[0], IOU_THRESHOLDS <= 0.62)


def test_match_predictions_duplicate_goes_to_highest_confidence():
    # predictions sorted by confidence: both overlap the single GT, the second one more
    correct = match_predictions(np.array([0, 0]), np.array([0]), np.array([[0.8, 0.9]]))
    assert correct[:, 0].tolist() == [True, False]


def test_match_predictions_greedy_not_hungarian():
    # pred0 overlaps gt0 (0.8) and gt1 (0.9); pred1 overlaps gt1 only (0.85).
    # Greedy: pred0 -> gt1 (its best), pred1 -> gt1 too; gt1 keeps pred0, so pred1 is FP and
    # gt0 stays unmatched although a one-to-one assignment with two matches exists.
    iou = np.array([[0.8, 0.0], [0.9, 0.85]])
    correct = match_predictions(np.array([0, 0]), np.array([0, 0]), iou)
    assert correct[:, 0].tolist() == [True, False]


def test_match_predictions_class_mismatch_is_not_a_match():
    correct = match_predictions(np.array([1]), np.array([0]), np.array([[0.99]]))
    assert not correct.any()


def test_compute_ap_perfect_detection_is_0995():
    # envelope is 1 up to recall 1 and 0 at the sentinel: the last trapezoid halves -> 1 - 0.005
    assert compute_ap(np.array([1.0]), np.array([1.0])) == pytest.approx(0.995, abs=1e-12)


def test_ap_per_class_tp_fp_tp_hand_computed():
    # 3 GT; predictions TP (0.9), FP (0.8), TP (0.7): recall 1/3,1/3,2/3, precision 1,1/2,2/3.
    # Envelope: 1 on [0,1/3], 2/3 on (1/3,2/3], then linear to 0 at recall 1: area 2/3.
    # 101-point trapezoid: +0.000556 at the jump (0.33..0.34) and -0.000022 at the kink -> 0.667201
    tp = np.repeat(np.array([[1], [0], [1]], bool), 10, 1)
    m = ap_per_class(tp, np.array([0.9, 0.8, 0.7]), np.zeros(3), np.zeros(3))
    np.testing.assert_allclose(m.ap[0], 0.667201, atol=2e-6)
    # class-mean F1 peaks (2/3) for confidences below 0.7; the first maximum is read
    assert m.p[0] == pytest.approx(2 / 3) and m.r[0] == pytest.approx(2 / 3)


def test_ap_per_class_empty_predictions_zero():
    m = ap_per_class(np.zeros((0, 10), bool), np.zeros(0), np.zeros(0), np.array([0, 0]))
    assert (m.map50, m.map, m.mp, m.mr) == (0.0, 0.0, 0.0, 0.0)
    assert m.n_gt.tolist() == [2]


def test_ap_per_class_empty_ground_truth_zero():
    m = ap_per_class(np.ones((2, 10), bool), np.array([0.9, 0.5]), np.array([0, 1]), np.zeros(0))
    assert len(m.classes) == 0
    assert m.to_dict() == {"P": 0.0, "R": 0.0, "map50": 0.0, "map": 0.0}


def test_ap_per_class_class_without_gt_ignored():
    tp = np.array([[True] * 10, [False] * 10])
    m = ap_per_class(tp, np.array([0.9, 0.8]), np.array([0, 1]), np.array([0]))
    assert m.classes.tolist() == [0]
    assert m.map50 == pytest.approx(0.995)


def test_smooth_uses_101_taps_for_1000_points():
    y = np.zeros(1000)
    y[500] = 1.0
    s = smooth(y, 0.1)
    assert s.shape == (1000,)
    assert (s > 0).sum() == 101
    assert s.max() == pytest.approx(1 / 101)


def _square(h, w, y0, x0, size):
    m = np.zeros((h, w), bool)
    m[y0 : y0 + size, x0 : x0 + size] = True
    return m


def test_metric_accumulator_perfect_and_empty_images():
    acc = MetricAccumulator(names={0: "disc_surface", 1: "disc_edge"})
    gm = _square(20, 20, 2, 2, 8)[None]
    box = np.array([[2.0, 2.0, 10.0, 10.0]])
    acc.update(pred_boxes=box, pred_conf=[0.9], pred_cls=[0], pred_masks=gm,
               gt_boxes=box, gt_cls=[0], gt_masks=gm)
    # an image without GT and without predictions changes nothing
    acc.update(pred_boxes=np.zeros((0, 4)), pred_conf=[], pred_cls=[], pred_masks=np.zeros((0, 20, 20), bool),
               gt_boxes=np.zeros((0, 4)), gt_cls=[], gt_masks=np.zeros((0, 20, 20), bool))
    out = acc.compute()
    assert out["box_map50"] == pytest.approx(0.995) and out["mask_map50"] == pytest.approx(0.995)
    assert out["mask_P"] == pytest.approx(1.0) and out["mask_R"] == pytest.approx(1.0)
    assert out["n_images"] == 2 and out["n_instances"] == 1
    assert "mask_map50_disc_surface" in out and "mask_map50_disc_edge" not in out


def test_metric_accumulator_mask_fp_box_tp():
    # same box, mask overlapping only a quarter: box TP, mask FP at every threshold
    acc = MetricAccumulator()
    gm = _square(20, 20, 2, 2, 8)[None]
    pm = _square(20, 20, 6, 6, 8)[None]
    box = np.array([[2.0, 2.0, 10.0, 10.0]])
    acc.update(pred_boxes=box, pred_conf=[0.9], pred_cls=[0], pred_masks=pm,
               gt_boxes=box, gt_cls=[0], gt_masks=gm)
    out = acc.compute()
    assert out["box_map50"] == pytest.approx(0.995)
    assert out["mask_map50"] == 0.0 and out["mask_map"] == 0.0
