"""Box geometry, the task-aligned assigner and the segmentation loss on hand-computed cases."""

import math

import numpy as np
import pytest
import torch

from sunkit.seg.assigner import TaskAlignedAssigner
from sunkit.seg.boxes import bbox_iou, xywh2xyxy, xyxy2xywh
from sunkit.seg.loss import SegmentationLoss, crop_mask


def test_bbox_iou_overlapping_squares_is_one_seventh():
    iou = bbox_iou(torch.tensor([0.0, 0, 2, 2]), torch.tensor([1.0, 1, 3, 3]))
    assert iou.item() == pytest.approx(1 / 7, abs=1e-6)


def test_bbox_iou_disjoint_boxes_is_zero():
    assert bbox_iou(torch.tensor([0.0, 0, 1, 1]), torch.tensor([2.0, 2, 3, 3])).item() == pytest.approx(
        0, abs=1e-9
    )


def test_bbox_iou_ciou_shifted_square_hand_case():
    # IoU 2/6; centres 1 apart; enclosing box 3 x 2 (diagonal^2 = 13); same aspect ratio -> v = 0
    ciou = bbox_iou(torch.tensor([0.0, 0, 2, 2]), torch.tensor([1.0, 0, 3, 2]), ciou=True)
    assert ciou.item() == pytest.approx(1 / 3 - 1 / 13, abs=1e-5)


def test_bbox_iou_ciou_aspect_term_hand_case():
    # concentric boxes 2x2 and 4x1: IoU 2/6, rho = 0, v = 4/pi^2 (atan(4) - atan(1))^2
    b1, b2 = torch.tensor([-1.0, -1, 1, 1]), torch.tensor([-2.0, -0.5, 2, 0.5])
    iou = 2 / 6
    v = 4 / math.pi**2 * (math.atan(4) - math.atan(1)) ** 2
    alpha = v / (v - iou + 1)
    assert bbox_iou(b2, b1, ciou=True).item() == pytest.approx(iou - alpha * v, abs=1e-5)


def test_xywh_xyxy_round_trip():
    boxes = torch.tensor([[10.0, 20.0, 4.0, 6.0], [0.5, 0.5, 1.0, 1.0]])
    assert torch.allclose(xyxy2xywh(xywh2xyxy(boxes)), boxes)
    assert xywh2xyxy(boxes)[0].tolist() == [8.0, 17.0, 12.0, 23.0]


def _grid(n: int = 8, stride: float = 8.0) -> torch.Tensor:
    ys, xs = torch.meshgrid(torch.arange(n) + 0.5, torch.arange(n) + 0.5, indexing="ij")
    return torch.stack([xs, ys], -1).view(-1, 2) * stride  # [n*n, 2] pixels


def test_assigner_positives_lie_inside_the_box():
    anc = _grid()
    gt = torch.tensor([[[8.0, 8.0, 40.0, 40.0]]])  # covers anchors 1..4 x 1..4 -> 16 candidates
    pd_boxes = gt.expand(1, anc.shape[0], 4).clone()
    scores = torch.full((1, anc.shape[0], 2), 0.5)
    labels, boxes, tscores, fg, idx = TaskAlignedAssigner(2, topk=10)(
        scores, pd_boxes, anc, torch.tensor([[[1]]]), gt, torch.ones(1, 1, 1, dtype=torch.bool)
    )
    assert int(fg.sum()) == 10
    inside = (anc[:, 0] > 8) & (anc[:, 0] < 40) & (anc[:, 1] > 8) & (anc[:, 1] < 40)
    assert bool(inside[fg[0]].all())
    assert set(labels[0][fg[0]].tolist()) == {1}
    # a perfect prediction: the normalised alignment of the best positive equals its IoU (1)
    assert tscores[0, :, 1].max().item() == pytest.approx(1.0, abs=1e-5)
    assert tscores[0, :, 0].abs().max().item() == 0.0


def test_assigner_conflict_keeps_the_box_with_larger_overlap():
    anc = torch.tensor([[20.0, 20.0]])
    gts = torch.tensor([[[0.0, 0.0, 40.0, 40.0], [10.0, 10.0, 30.0, 30.0]]])
    pd_boxes = torch.tensor([[[10.0, 10.0, 30.0, 30.0]]])  # identical to the second box
    _, boxes, _, fg, idx = TaskAlignedAssigner(1, topk=10)(
        torch.full((1, 1, 1), 0.9), pd_boxes, anc, torch.zeros(1, 2, 1), gts, torch.ones(1, 2, 1)
    )
    assert bool(fg[0, 0]) and int(idx[0, 0]) == 1
    assert boxes[0, 0].tolist() == [10.0, 10.0, 30.0, 30.0]


def test_assigner_padding_rows_are_never_assigned():
    anc = _grid()
    gt = torch.tensor([[[8.0, 8.0, 40.0, 40.0]]])
    _, _, tscores, fg, _ = TaskAlignedAssigner(2)(
        torch.full((1, 64, 2), 0.5), gt.expand(1, 64, 4), anc, torch.zeros(1, 1, 1), gt, torch.zeros(1, 1, 1)
    )
    assert not fg.any() and tscores.sum() == 0


def test_crop_mask_zeroes_pixels_outside_the_box():
    out = crop_mask(torch.ones(1, 4, 6), torch.tensor([[1.0, 1.0, 3.0, 4.0]]))
    expected = np.zeros((4, 6))
    expected[1:4, 1:3] = 1
    assert np.array_equal(out[0].numpy(), expected)


def _fake_preds(bs: int, nc: int, size: int = 64, seed: int = 0, requires_grad: bool = True):
    g = torch.Generator().manual_seed(seed)
    feats = [
        torch.randn(bs, 64 + nc, size // s, size // s, generator=g, requires_grad=requires_grad)
        for s in (8, 16, 32)
    ]
    a = sum((size // s) ** 2 for s in (8, 16, 32))
    coeffs = torch.randn(bs, 32, a, generator=g, requires_grad=requires_grad)
    proto = torch.randn(bs, 32, size // 4, size // 4, generator=g, requires_grad=requires_grad)
    return feats, coeffs, proto


def _one_box_batch(bs: int = 2, size: int = 64):
    masks = torch.zeros(bs, size // 4, size // 4, dtype=torch.uint8)
    masks[0, 4:12, 4:12] = 1  # the box below at 1/4 resolution
    return {
        "batch_idx": torch.tensor([0.0]),
        "cls": torch.tensor([1.0]),
        "bboxes": torch.tensor([[0.5, 0.5, 0.5, 0.5]]),
        "masks": masks,
    }


def test_loss_without_targets_has_only_classification():
    crit = SegmentationLoss(num_classes=2, strides=[8, 16, 32])
    preds = _fake_preds(2, 2)
    batch = {
        "batch_idx": torch.zeros(0),
        "cls": torch.zeros(0),
        "bboxes": torch.zeros(0, 4),
        "masks": torch.zeros(2, 16, 16, dtype=torch.uint8),
    }
    total, items = crit(preds, batch)
    assert items[0] == 0 and items[1] == 0 and items[3] == 0 and items[2] > 0
    total.backward()
    assert preds[2].grad is not None and preds[1].grad is not None


def test_loss_with_targets_is_finite_and_scaled_by_batch():
    crit = SegmentationLoss(num_classes=2, strides=[8, 16, 32])
    total, items = crit(_fake_preds(2, 2), _one_box_batch())
    assert torch.isfinite(total) and (items > 0).all()
    assert total.item() == pytest.approx(items.sum().item() * 2, rel=1e-5)


def test_loss_box_terms_vanish_for_a_perfect_box_prediction():
    crit = SegmentationLoss(num_classes=2, strides=[8, 16, 32])
    feats, coeffs, proto = _fake_preds(1, 2, requires_grad=False)
    # every P3 anchor predicts ltrb distances that reproduce the GT box [16, 16, 48, 48] px exactly:
    # anchor-to-edge distances are k + 0.5 cells, so half the DFL mass goes to bin k and half to k + 1
    box = torch.tensor([16.0, 16.0, 48.0, 48.0]) / 8
    p3 = feats[0]
    p3[:, :64] = -20.0
    for r in range(8):
        for c in range(8):
            ax, ay = c + 0.5, r + 0.5
            d = [ax - box[0], ay - box[1], box[2] - ax, box[3] - ay]
            for side, dist in enumerate(d):
                k = int(min(max(math.floor(dist.item()), 0), 14))
                p3[0, side * 16 + k, r, c] = 20.0
                p3[0, side * 16 + k + 1, r, c] = 20.0
    for f in feats[1:]:
        f[:, :64] = 0.0
    batch = {
        "batch_idx": torch.tensor([0.0]),
        "cls": torch.tensor([0.0]),
        "bboxes": torch.tensor([[0.5, 0.5, 0.5, 0.5]]),
        "masks": torch.zeros(1, 16, 16, dtype=torch.uint8),
    }
    _, items = crit((feats, coeffs, proto), batch)
    # the ten positives are P3 anchors inside the box, whose predicted boxes equal the GT: CIoU 1
    assert items[0].item() < 1e-4


def test_loss_skip_empty_masks_drops_instances_vanished_at_quarter_resolution():
    batch = _one_box_batch()
    batch["masks"] = torch.zeros_like(batch["masks"])  # the instance's mask vanished at 1/4
    ref = SegmentationLoss(num_classes=2, strides=[8, 16, 32])
    skip = SegmentationLoss(num_classes=2, strides=[8, 16, 32], skip_empty_masks=True)
    _, items_ref = ref(_fake_preds(2, 2), batch)
    _, items_skip = skip(_fake_preds(2, 2), batch)
    assert items_ref[1] > 0 and items_skip[1] == 0
    assert torch.allclose(items_ref[[0, 2, 3]], items_skip[[0, 2, 3]])


def test_loss_skip_empty_masks_keeps_visible_masks():
    ref = SegmentationLoss(num_classes=2, strides=[8, 16, 32])
    skip = SegmentationLoss(num_classes=2, strides=[8, 16, 32], skip_empty_masks=True)
    _, a = ref(_fake_preds(2, 2), _one_box_batch())
    _, b = skip(_fake_preds(2, 2), _one_box_batch())
    assert torch.allclose(a, b)


def test_boundary_pixels_one_pixel_either_side_of_the_outline():
    from sunkit.seg.loss import boundary_pixels

    m = torch.zeros(1, 9, 9)
    m[0, 2:7, 2:7] = 1.0  # a 5 x 5 square
    b = boundary_pixels(m)[0]
    # the ring just outside (7 x 7 outline) and just inside (5 x 5 outline) the square
    assert b[1:8, 1:8].sum() == 7 * 7 - 3 * 3
    assert b[4, 4] == 0 and b[0, 0] == 0
    full = boundary_pixels(torch.ones(1, 5, 5))
    assert full.sum() == 0  # a mask that fills the frame has no outline


@pytest.mark.parametrize("option, value", [("mask_boundary_weight", 4.0), ("mask_profile_weight", 1.0)])
def test_a_mask_loss_option_at_zero_is_the_plain_loss_and_changes_only_the_mask_term(option, value):
    plain = SegmentationLoss(num_classes=2, strides=[8, 16, 32])
    zero = SegmentationLoss(num_classes=2, strides=[8, 16, 32], **{option: 0.0})
    weighted = SegmentationLoss(num_classes=2, strides=[8, 16, 32], **{option: value})
    _, a = plain(_fake_preds(2, 2), _one_box_batch())
    _, b = zero(_fake_preds(2, 2), _one_box_batch())
    preds = _fake_preds(2, 2)
    total, c = weighted(preds, _one_box_batch())
    assert torch.equal(a, b)
    assert torch.allclose(a[[0, 2, 3]], c[[0, 2, 3]])
    assert torch.isfinite(c).all() and c[1] > 0 and not torch.isclose(a[1], c[1])
    total.backward()
    assert preds[2].grad is not None and preds[2].grad.abs().sum() > 0
    with pytest.raises(ValueError, match=option):
        SegmentationLoss(num_classes=2, strides=[8, 16, 32], **{option: -1.0})


def test_band_profiles_sum_the_band_width_along_its_long_axis():
    from sunkit.seg.loss import band_profiles

    gt = torch.zeros(1, 20, 40)
    gt[0, 8:12, 4:36] = 1.0  # a horizontal band 4 px wide, 32 px long
    pred_same, gt_p = band_profiles(gt.clone(), gt, bins=8)
    assert torch.allclose(gt_p, torch.full((1, 8), 16.0))  # 4 px wide x 4 px per bin
    assert torch.equal(pred_same, gt_p)
    wide = gt.clone()
    wide[0, 12:14, 4:20] = 1.0  # 2 px more in the first half of the band
    pred_wide, _ = band_profiles(wide, gt, bins=8)
    assert torch.allclose(pred_wide[0, :4], torch.full((4,), 24.0)) and torch.allclose(pred_wide[0, 4:], gt_p[0, 4:])
    beyond = gt.clone()
    beyond[0, 8:12, 36:40] = 1.0  # past the band's end: not in the profile
    assert torch.equal(band_profiles(beyond, gt, bins=8)[0], gt_p)
    tall = gt.permute(0, 2, 1).contiguous()  # the same band standing up: the same profile
    assert torch.allclose(band_profiles(tall.clone(), tall, bins=8)[1], gt_p)
    empty = band_profiles(torch.rand(1, 5, 5), torch.zeros(1, 5, 5), bins=4)[1]
    assert torch.equal(empty, torch.zeros(1, 4))
