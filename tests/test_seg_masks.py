"""sunkit.seg.masks: logit resampling at the original resolution, box crops, the guided filter and
placing a crop's result back into the image."""

import numpy as np
import torch
from test_seg_zoom import _result

from sunkit.seg.letterbox import letterbox
from sunkit.seg.masks import (
    crop_to_boxes,
    guided_filter,
    masks_in_boxes,
    paste_result,
    resample_logits,
    soft_masks_in_boxes,
)


def test_resample_logits_linear_function_exact():
    # logits linear in the original coordinates are reproduced exactly by bilinear resampling
    h0, w0 = 50, 70
    _, ratio, pad = letterbox(np.zeros((h0, w0, 3), np.uint8), (64, 64))
    jj, ii = np.meshgrid(np.arange(16), np.arange(16))
    x_orig = (4 * (jj + 0.5) - pad[0]) / ratio[0]
    y_orig = (4 * (ii + 0.5) - pad[1]) / ratio[1]
    x_line, y_line = 33.3, 21.7
    logits = torch.tensor(np.stack([x_line - x_orig, y_line - y_orig]), dtype=torch.float64)
    out = resample_logits(logits, ratio, pad, (h0, w0))
    assert isinstance(out, np.ndarray) and out.dtype == np.float64
    cx = np.arange(w0) + 0.5
    cy = np.arange(h0) + 0.5
    np.testing.assert_array_equal(out[0] > 0, np.broadcast_to(cx < x_line, (h0, w0)))
    np.testing.assert_array_equal(out[1] > 0, np.broadcast_to((cy < y_line)[:, None], (h0, w0)))
    np.testing.assert_allclose(out[0][:, 5:-5], np.broadcast_to(x_line - cx[5:-5], (h0, w0 - 10)), atol=1e-9)


def test_masks_in_boxes_equals_full_resample_then_crop():
    g = torch.Generator().manual_seed(3)
    _, ratio, pad = letterbox(np.zeros((50, 70, 3), np.uint8), (64, 64))
    logits = torch.randn(3, 16, 16, generator=g, dtype=torch.float64)
    boxes = torch.tensor([[3.2, 4.7, 40.1, 30.5], [0.0, 0.0, 70.0, 50.0], [60.0, 45.0, 61.0, 45.2]], dtype=torch.float64)
    full = crop_to_boxes(resample_logits(logits, ratio, pad, (50, 70)), boxes) > 0
    np.testing.assert_array_equal(masks_in_boxes(logits, boxes, ratio, pad, (50, 70)), full)
    # a tensor in, a tensor out (training's validation)
    as_tensor = crop_to_boxes(torch.from_numpy(resample_logits(logits, ratio, pad, (50, 70))), boxes)
    assert isinstance(as_tensor, torch.Tensor)
    np.testing.assert_array_equal(as_tensor.numpy() > 0, full)


def test_masks_in_boxes_thresholds_and_soft_probabilities_agree():
    g = torch.Generator().manual_seed(4)
    _, ratio, pad = letterbox(np.zeros((50, 70, 3), np.uint8), (64, 64))
    logits = torch.randn(3, 16, 16, generator=g, dtype=torch.float64)
    boxes = torch.tensor([[3.2, 4.7, 40.1, 30.5], [0.0, 0.0, 70.0, 50.0], [60.0, 45.0, 61.0, 45.2]], dtype=torch.float64)
    prob = torch.sigmoid(torch.from_numpy(resample_logits(logits, ratio, pad, (50, 70))))
    thr = np.array([0.3, 0.7, 0.5])
    full = crop_to_boxes((prob > torch.tensor(thr)[:, None, None]).double(), boxes) > 0
    bm = soft_masks_in_boxes(logits, boxes, ratio, pad, (50, 70), thresholds=thr, soft=[0, 1, 2])
    out, soft = bm.masks, bm.probs
    np.testing.assert_array_equal(masks_in_boxes(logits, boxes, ratio, pad, (50, 70), thresholds=thr), out)
    np.testing.assert_array_equal(out, full.numpy())
    assert sorted(soft) == [0, 1]  # the third box holds no pixel centre
    r0, c0, p = soft[1].row0, soft[1].col0, soft[1].prob
    assert (r0, c0, p.shape) == (0, 0, (50, 70)) and p.dtype == np.float32
    np.testing.assert_allclose(p, prob[1].numpy(), atol=1e-6)
    r0, c0, p = soft[0].row0, soft[0].col0, soft[0].prob
    assert (r0, c0) == (5, 3)
    np.testing.assert_array_equal(p > thr[0], out[0][r0:r0 + p.shape[0], c0:c0 + p.shape[1]])
    assert out[0].sum() == (p > thr[0]).sum()  # nothing outside the box


def test_guided_filter_snaps_blurred_mask_to_image_edge():
    guide = np.zeros((40, 60, 3), np.uint8)
    guide[:, 27:] = 255  # image edge between columns 26 and 27
    ramp = np.clip((np.arange(60) - 20) / 16.0, 0, 1).astype(np.float32)  # 0.5 crossing at column 28
    out = guided_filter(guide, np.broadcast_to(ramp, (40, 60)).copy(), radius_px=6, eps=1e-4)
    assert (np.nonzero(out[20] > 0.5)[0][0]) == 27
    assert not (ramp > 0.5)[27]


def test_paste_moves_a_crop_result_into_the_image_and_cuts_the_outside():
    crop = _result([[0, 0, 10, 10], [30, 30, 40, 40]], [0, 1], [0.9, 0.8], shape=(40, 40))
    out = paste_result(crop, (-5, 20), (50, 30))  # crop pixel (u, v) is image pixel (u - 5, v + 20)
    assert out.masks.shape == (2, 50, 30)
    np.testing.assert_array_equal(out.masks[0], np.pad(np.ones((10, 5), bool), ((20, 20), (0, 25))))
    # the second detection lands at x 25..35, y 50..60: outside a 50-row image, so it is dropped
    assert out.classes.tolist() == [0] and out.scores.tolist() == [0.9]
    np.testing.assert_allclose(out.boxes, [[0, 20, 5, 30]])


def test_inside_crop_drops_boxes_a_crop_border_cuts_inside_the_image():
    from sunkit.seg.masks import inside_crop

    boxes = np.array([[10, 10, 50, 50], [0, 10, 40, 40], [10, 10, 100, 40], [5, 5, 99.5, 90]], float)
    # a 100 px crop at (50, 20) in a 300 x 200 image: every border lies inside the image
    assert inside_crop(boxes, 100, (50, 20), (200, 300)).tolist() == [True, False, False, False]
    # at the image's top-left corner its left and top borders are the image's own
    assert inside_crop(boxes, 100, (0, 0), (200, 300)).tolist() == [True, True, False, False]
    # a crop wider than a portrait image (it reaches past both sides): no side border cuts
    assert inside_crop(boxes, 100, (-10, 50), (300, 80)).tolist() == [True, True, True, True]
