"""sunkit.seg.result: the segmentation result and its records."""

import dataclasses

import numpy as np
import pytest
from test_seg_zoom import _result

from sunkit.seg.result import BoxProbability, SegResult


def _detections():
    inst = np.zeros((3, 6, 8), bool)
    inst[0, 0:2, 0:2] = True  # class 0, best
    inst[1, 3:5, 3:6] = True  # class 1
    inst[2, 4:6, 6:8] = True  # class 0, second
    boxes = np.array([[0, 0, 2, 2], [3, 3, 6, 5], [6, 4, 8, 6]], float)
    return inst, boxes, np.array([0.9, 0.6, 0.3]), np.array([0, 1, 0], np.int64)


def test_from_detections_makes_the_class_masks_by_merge():
    inst, boxes, scores, classes = _detections()
    best = SegResult.from_detections(inst, boxes, scores, classes, 2, "best")
    union = SegResult.from_detections(inst, boxes, scores, classes, 2, "union")
    np.testing.assert_array_equal(best.masks[0], inst[0])
    np.testing.assert_array_equal(union.masks[0], inst[0] | inst[2])
    np.testing.assert_array_equal(best.masks[1], inst[1])
    assert best.instance_masks is inst and best.merge == "best" and union.merge == "union"
    empty = SegResult.from_detections(inst[:0], boxes[:0], scores[:0], classes[:0], 2, "best")
    assert empty.masks.shape == (2, 6, 8) and not empty.masks.any()


def test_above_keeps_the_confident_detections_and_rebuilds_the_masks():
    res = SegResult.from_detections(*_detections(), 2, "union")
    assert res.above(0.1) is res  # every detection passes: the same result
    high = res.above(0.5)
    assert high.scores.tolist() == [0.9, 0.6] and high.classes.tolist() == [0, 1]
    np.testing.assert_array_equal(high.masks[0], res.instance_masks[0])  # the union lost the 0.3 detection
    assert high.above(0.6).classes.tolist() == [0]  # strictly above, as NMS compares


def test_class_score_and_summary_row():
    res = SegResult.from_detections(*_detections(), 2, "best")
    assert res.class_score(0) == pytest.approx(0.9) and res.class_score(1) == pytest.approx(0.6)
    assert res.above(0.7).class_score(1) is None
    assert res.to_dict() == {"n_detections": 3, "disc_surface_conf": 0.9, "disc_surface_area_px": 4,
                             "disc_edge_conf": 0.6, "disc_edge_area_px": 6}


def test_records_are_frozen():
    with pytest.raises(dataclasses.FrozenInstanceError):
        BoxProbability(0, 0, np.zeros((1, 1), np.float32)).row0 = 1


def test_head_box_joins_the_nearby_best_detection_of_each_class_only():
    res = _result([[10, 10, 20, 20], [12, 19, 22, 24], [30, 30, 38, 38], [0, 0, 2, 2]], [0, 1, 1, 0],
                  [0.9, 0.8, 0.7, 0.6])
    np.testing.assert_allclose(res.head_box(), [10, 10, 22, 24])
    far = _result([[10, 10, 20, 20], [30, 30, 38, 38]], [0, 1], [0.9, 0.8])
    np.testing.assert_allclose(far.head_box(), [10, 10, 20, 20])
    assert _result([], [], []).head_box() is None


def test_with_classes_from_takes_one_class_from_another_result():
    inst, boxes, scores, classes = _detections()
    main = SegResult.from_detections(inst, boxes, scores, classes, 2, "best")
    other_inst = np.zeros((2, 6, 8), bool)
    other_inst[0, 0:3, 4:8] = True  # class 1, scored above everything of main
    other_inst[1, 0:1, 0:1] = True  # class 0: not taken
    other = SegResult.from_detections(other_inst, np.array([[4, 0, 8, 3], [0, 0, 1, 1]], float),
                                      np.array([0.95, 0.99]), np.array([1, 0], np.int64), 2, "best")
    out = main.with_classes_from(other, [1])
    np.testing.assert_array_equal(out.masks[1], other_inst[0])
    np.testing.assert_array_equal(out.masks[0], main.masks[0])
    assert out.classes.tolist() == [1, 0, 0] and out.scores.tolist() == [0.95, 0.9, 0.3]
    none = main.with_classes_from(SegResult.from_detections(inst[:0], boxes[:0], scores[:0], classes[:0], 2,
                                                            "best"), [1])
    assert not none.masks[1].any() and none.classes.tolist() == [0, 0]


def test_subset_and_joined_keep_detections_sorted_and_rebuild_class_masks():
    inst = np.zeros((3, 8, 8), bool)
    inst[0, :2], inst[1, 2:4], inst[2, 4:6] = True, True, True
    a = SegResult.from_detections(inst[:2], np.array([[0, 0, 8, 2], [0, 2, 8, 4]], float), np.array([0.9, 0.5]),
                                  np.array([0, 1]), 2, "best")
    b = SegResult.from_detections(inst[2:], np.array([[0, 4, 8, 6]], float), np.array([0.7]), np.array([0]), 2,
                                  "best")
    j = a.joined(b)
    assert j.scores.tolist() == [0.9, 0.7, 0.5] and j.classes.tolist() == [0, 0, 1]
    assert (j.masks[0] == inst[0]).all() and (j.masks[1] == inst[1]).all()
    s = j.subset(np.array([False, True, True]))
    assert s.scores.tolist() == [0.7, 0.5] and (s.masks[0] == inst[2]).all()
