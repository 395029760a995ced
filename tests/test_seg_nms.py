"""Torch-only NMS (class-aware, score-sorted)."""

import pytest
import torch

from sunkit.seg.nms import MAX_WH, box_iou, nms, non_max_suppression, xywh2xyxy


def _reference_nms(boxes, scores, thr):
    """Brute-force greedy NMS over an explicit IoU matrix."""
    order = torch.argsort(scores, descending=True, stable=True)
    iou = box_iou(boxes, boxes)
    keep, removed = [], set()
    for i in order.tolist():
        if i in removed:
            continue
        keep.append(i)
        removed.update(torch.nonzero(iou[i] > thr).view(-1).tolist())
    return keep


def _raw(boxes_xywh, scores, coeffs=None):
    """Build a (1, 4+nc+32, A) prediction tensor."""
    a = boxes_xywh.shape[0]
    coeffs = torch.zeros(a, 32) if coeffs is None else coeffs
    return torch.cat([boxes_xywh, scores, coeffs], 1).T[None]


def test_xywh2xyxy_centre_size():
    out = xywh2xyxy(torch.tensor([[10.0, 20.0, 4.0, 6.0]]))
    assert out.tolist() == [[8.0, 17.0, 12.0, 23.0]]


def test_nms_matches_bruteforce_random():
    g = torch.Generator().manual_seed(0)
    xy = torch.rand(300, 2, generator=g) * 100
    boxes = torch.cat([xy, xy + torch.rand(300, 2, generator=g) * 40 + 1], 1)
    scores = torch.rand(300, generator=g)
    assert nms(boxes, scores, 0.5).tolist() == _reference_nms(boxes, scores, 0.5)


def test_nms_max_keep_is_prefix():
    g = torch.Generator().manual_seed(1)
    xy = torch.rand(200, 2, generator=g) * 200
    boxes = torch.cat([xy, xy + 10], 1)
    scores = torch.rand(200, generator=g)
    full = nms(boxes, scores, 0.7)
    assert nms(boxes, scores, 0.7, max_keep=7).tolist() == full[:7].tolist()


def test_nms_iou_equal_threshold_kept():
    # IoU exactly 0.5 is not "greater than" 0.5: both kept (torchvision semantics)
    boxes = torch.tensor([[0.0, 0.0, 2.0, 1.0], [0.0, 0.0, 1.0, 1.0]])
    assert nms(boxes, torch.tensor([0.9, 0.8]), 0.5).tolist() == [0, 1]


def test_non_max_suppression_conf_filter_and_order():
    boxes = torch.tensor([[50.0, 50, 20, 20], [52, 50, 20, 20], [200, 200, 10, 10], [300, 300, 10, 10]])
    scores = torch.tensor([[0.8, 0.1], [0.9, 0.1], [0.1, 0.6], [0.2, 0.2]])
    out = non_max_suppression(_raw(boxes, scores), conf=0.25, iou=0.7)[0]
    assert out.shape == (2, 38)
    # the two overlapping boxes collapse to the 0.9 one; the 0.2 box is below conf
    assert out[:, 4].tolist() == pytest.approx([0.9, 0.6])
    assert out[:, 5].tolist() == [0.0, 1.0]
    assert out[0, :4].tolist() == [42.0, 40.0, 62.0, 60.0]


def test_non_max_suppression_class_aware_keeps_other_class():
    boxes = torch.tensor([[50.0, 50, 20, 20], [50, 50, 20, 20]])
    scores = torch.tensor([[0.9, 0.0], [0.0, 0.8]])
    aware = non_max_suppression(_raw(boxes, scores), conf=0.25)[0]
    agnostic = non_max_suppression(_raw(boxes, scores), conf=0.25, agnostic=True)[0]
    assert aware.shape[0] == 2 and agnostic.shape[0] == 1
    assert MAX_WH == 7680


def test_non_max_suppression_multi_label_one_row_per_class():
    boxes = torch.tensor([[50.0, 50, 20, 20]])
    scores = torch.tensor([[0.9, 0.4]])
    single = non_max_suppression(_raw(boxes, scores), conf=0.25)[0]
    multi = non_max_suppression(_raw(boxes, scores), conf=0.25, multi_label=True)[0]
    assert single[:, 5].tolist() == [0.0]
    assert multi[:, 5].tolist() == [0.0, 1.0]


def test_non_max_suppression_carries_mask_coefficients():
    boxes = torch.tensor([[50.0, 50, 20, 20]])
    coeffs = torch.arange(32, dtype=torch.float32)[None]
    out = non_max_suppression(_raw(boxes, torch.tensor([[0.9, 0.1]]), coeffs), conf=0.25)[0]
    assert out[0, 6:].tolist() == coeffs[0].tolist()


def test_non_max_suppression_max_det_and_empty():
    g = torch.Generator().manual_seed(2)
    xy = torch.rand(500, 2, generator=g) * 7000
    boxes = torch.cat([xy, torch.full((500, 2), 5.0)], 1)
    scores = torch.rand(500, 2, generator=g) * 0.5 + 0.5
    out = non_max_suppression(_raw(boxes, scores), conf=0.25, max_det=300)[0]
    assert out.shape[0] == 300
    assert bool((out[1:, 4] <= out[:-1, 4]).all())
    empty = non_max_suppression(_raw(boxes, scores * 0), conf=0.25)[0]
    assert empty.shape == (0, 38)
