"""sunkit.seg.tta: the test-time flip, through the predictor and on hand-made passes."""

import numpy as np
import pytest
import torch
from test_seg_zoom import REFERENCE, ContentModel, _iou, _thin_rim_scene

from sunkit.seg.predict import Predictor
from sunkit.seg.result import SegResult, SoftMask, SoftResult
from sunkit.seg.tta import fuse_crops, fuse_mirrored, place_probabilities


class LeftHalfMaskModel(ContentModel):
    """Boxes as ContentModel, but its red-mask prototype is switched off in the right half of the
    input: a model that segments only one side of each region, as a biased real model may."""

    def forward(self, x):
        preds, proto = super().forward(x)
        proto = proto.clone()
        proto[:, 0, :, proto.shape[-1] // 2:] = -5.0
        return preds, proto


class MarkerModel(ContentModel):
    """Finds the green region (class 1) only when a blue marker lies in the image's left half, i.e.
    in the unmirrored run; scores it ``edge_score`` there."""

    def __init__(self, edge_score: float):
        super().__init__()
        self.edge_score = edge_score

    def forward(self, x):
        preds, proto = super().forward(x)
        preds = preds.clone()
        for b in range(x.shape[0]):  # per image: the predictor sends an image and its mirror as one batch
            blue = (x[b, 2] > 0.5) & (x[b, 0] < 0.5) & (x[b, 1] < 0.5)
            cols = torch.nonzero(blue, as_tuple=True)[1]
            left = len(cols) > 0 and cols.float().mean().item() < x.shape[3] / 2
            preds[b, 5] = preds[b, 5].clamp(max=self.edge_score) if left else 0.0
        return preds, proto


def _marked_scene():
    color, gt, labels = _thin_rim_scene()
    color[200:260, 250:262] = (0, 0, 255)  # left of the head centre (x 300), inside the zoom crop
    return color, gt


def test_flip_tta_of_a_mirror_symmetric_model_matches_the_single_run():
    color, gt, _ = _thin_rim_scene()
    one = Predictor(ContentModel(), REFERENCE.replace(imgsz=128, zoom=True)).predict(color)
    tta = Predictor(ContentModel(), REFERENCE.replace(imgsz=128, zoom=True, flip_tta=True)).predict(color)
    assert tta.classes.tolist() == one.classes.tolist() and tta.scores == pytest.approx(one.scores)
    np.testing.assert_allclose(tta.boxes, one.boxes, atol=1.0)
    for c in (0, 1):
        assert _iou(tta.masks[c], one.masks[c]) > 0.95 and _iou(tta.masks[c], gt[c]) > 0.6


def test_flip_tta_averages_the_mirrored_probabilities_and_thresholds_them():
    color, gt, _ = _thin_rim_scene()
    cols = np.nonzero(gt[0].any(0))[0]
    mid = (cols[0] + cols[-1] + 1) // 2
    one = Predictor(LeftHalfMaskModel(), REFERENCE.replace(imgsz=128, zoom=True)).predict(color)
    assert not one.masks[0][:, mid + 4:].any()  # one run: the disc's right half is missing
    low = Predictor(LeftHalfMaskModel(), REFERENCE.replace(imgsz=128, zoom=True, flip_tta=True, mask_threshold=(0.4, 0.5))).predict(color)
    # each half is seen (p ~ 1) by one run and not (p ~ 0) by the other: mean ~ 0.5 > 0.4 -> both halves
    assert _iou(low.masks[0], gt[0]) > 0.9 and _iou(low.masks[0], one.masks[0]) < 0.6
    high = Predictor(LeftHalfMaskModel(), REFERENCE.replace(imgsz=128, zoom=True, flip_tta=True, mask_threshold=(0.6, 0.5))).predict(color)
    assert not high.masks[0].any() and 0 not in high.classes.tolist()  # mean < 0.6 everywhere: dropped
    assert _iou(high.masks[1], gt[1]) > 0.6  # the other class keeps its own threshold


def test_flip_tta_scores_a_class_seen_by_one_run_as_half():
    color, gt = _marked_scene()
    base = Predictor(MarkerModel(0.8), REFERENCE.replace(imgsz=128, zoom=True)).predict(color)
    assert base.class_score(1) == pytest.approx(0.8)
    tta = Predictor(MarkerModel(0.8), REFERENCE.replace(imgsz=128, zoom=True, flip_tta=True)).predict(color)
    assert tta.class_score(1) == pytest.approx(0.4) and tta.class_score(0) == pytest.approx(0.9)
    assert _iou(tta.masks[1], base.masks[1]) > 0.95  # the mask of the one run that found it
    weak = Predictor(MarkerModel(0.4), REFERENCE.replace(imgsz=128, zoom=True, flip_tta=True, conf=0.25)).predict(color)
    assert weak.class_score(1) is None and not weak.masks[1].any()  # 0.2 after fusion: below conf


def _soft(box, score, prob, row0=0, col0=0, threshold=0.5):
    return SoftMask(np.array(box, float), score, row0, col0, np.asarray(prob, np.float32), threshold)


def test_fuse_mirrored_averages_both_runs_and_mirrors_the_second_back():
    h0, w0 = 4, 6
    inst = np.zeros((1, h0, w0), bool)
    inst[0, 1:3, 0:2] = True
    res = SegResult.from_detections(inst, np.array([[0.0, 1.0, 2.0, 3.0]]), np.array([0.8]), np.array([0]), 2, "best")
    soft = {0: _soft([0, 1, 2, 3], 0.8, np.full((2, 2), 0.9), row0=1, col0=0)}
    # the mirrored run saw the same region at columns 4..5 of the mirror image, with probability 0.3
    soft_m = {0: _soft([4, 1, 6, 3], 0.6, np.full((2, 2), 0.3), row0=1, col0=4)}
    fused = fuse_mirrored(res, soft, soft_m)
    np.testing.assert_allclose(fused.probs[0][1:3, 0:2], 0.6)  # (0.9 + 0.3) / 2, mirrored back onto the same pixels
    assert fused.probs[0].sum() == pytest.approx(0.6 * 4)
    assert fused.result.scores.tolist() == pytest.approx([0.7]) and fused.result.classes.tolist() == [0]
    np.testing.assert_allclose(fused.result.boxes, [[0, 1, 2, 3]])
    np.testing.assert_array_equal(fused.result.masks[0], inst[0])
    # a class only the mirrored run found: half its score, its own probability, its own threshold
    none = SegResult.from_detections(np.zeros((0, h0, w0), bool), np.zeros((0, 4)), np.zeros(0), np.zeros(0, np.int64),
                                     2, "best")
    low = fuse_mirrored(none, {}, {1: _soft([4, 1, 6, 3], 0.6, np.full((2, 2), 0.3), row0=1, col0=4, threshold=0.2)})
    assert low.result.classes.tolist() == [1] and low.result.scores.tolist() == pytest.approx([0.3])
    assert low.result.masks[1][1:3, 0:2].all() and low.result.masks[1].sum() == 4
    np.testing.assert_allclose(low.probs[1][1:3, 0:2], 0.3)
    high = fuse_mirrored(none, {}, soft_m)  # 0.3 is below its threshold 0.5: the detection is dropped
    assert len(high.result.scores) == 0 and 1 not in high.result.classes and 0 in high.probs


def test_place_probabilities_fills_the_box_and_keeps_the_asked_classes():
    soft = {0: _soft([1, 1, 3, 2], 0.9, [[0.2, 0.7]], row0=1, col0=1), 1: _soft([0, 0, 1, 1], 0.5, [[0.4]])}
    maps = place_probabilities(soft, (3, 4), {0})
    assert list(maps) == [0] and maps[0].dtype == np.float32 and maps[0].shape == (3, 4)
    np.testing.assert_allclose(maps[0][1, 1:3], [0.2, 0.7])
    assert maps[0].sum() == pytest.approx(0.9)


def _crop_result(shape, box, score, cls=1, other=None):
    """A crop's SoftResult: one detection of ``cls`` (mask = its box) and optionally ``other``
    (box, score, class) kept beside it."""
    dets = [(box, score, cls)] + ([other] if other else [])
    inst = np.zeros((len(dets), *shape), bool)
    for k, (b, _, _) in enumerate(dets):
        inst[k, b[1]:b[3], b[0]:b[2]] = True
    res = SegResult.from_detections(inst, np.array([d[0] for d in dets], float), np.array([d[1] for d in dets]),
                                    np.array([d[2] for d in dets], np.int64), 2, "best")
    return res


def test_fuse_crops_averages_the_crops_that_found_the_class_in_the_base_crops_pixels():
    # base crop 8 x 8 at image (10, 20); a larger crop 10 x 10 at (9, 19); a third crop that missed
    base = _crop_result((8, 8), (2, 2, 5, 5), 0.8, other=((0, 0, 1, 1), 0.95, 0))
    p_base = np.zeros((8, 8), np.float32)
    p_base[2:5, 2:5] = 0.9
    big = _crop_result((10, 10), (3, 3, 7, 6), 0.6)
    p_big = np.zeros((10, 10), np.float32)
    p_big[3:6, 3:7] = 0.3  # in base pixels: rows 2..4, cols 2..5
    miss = SegResult.from_detections(np.zeros((0, 6, 6), bool), np.zeros((0, 4)), np.zeros(0), np.zeros(0, np.int64),
                                     2, "best")
    softs = [SoftResult(base, {1: p_base, 0: np.zeros((8, 8), np.float32)}), SoftResult(big, {1: p_big}),
             SoftResult(miss, {})]
    out = fuse_crops(softs, [(10, 20), (9, 19), (11, 21)], 0, 1, threshold=0.5)
    assert out.masks.shape == (2, 8, 8)
    # mean of the two crops that found it: 0.6 on the 3 x 3 both cover, 0.15 on the column only the big one does
    assert out.masks[1][2:5, 2:5].all() and out.masks[1].sum() == 9
    k = int(np.flatnonzero(out.classes == 1)[0])
    assert out.scores[k] == pytest.approx((0.8 + 0.6 + 0.0) / 3)  # the miss scores 0
    np.testing.assert_allclose(out.boxes[k], [(2 + 2) / 2, (2 + 2) / 2, (5 + 6) / 2, (5 + 5) / 2])
    assert out.classes.tolist() == [0, 1] and out.scores[0] == pytest.approx(0.95)  # the other class kept
    low = fuse_crops(softs, [(10, 20), (9, 19), (11, 21)], 0, 1, threshold=0.1)
    assert low.masks[1].sum() == 12  # 0.15 > 0.1: the big crop's extra column joins
    high = fuse_crops(softs, [(10, 20), (9, 19), (11, 21)], 0, 1, threshold=0.7)
    assert 1 not in high.classes.tolist() and 0 in high.classes.tolist()  # 0.6 < 0.7 everywhere: dropped
