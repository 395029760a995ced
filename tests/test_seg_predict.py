"""Letterbox geometry and the predictor round trip on label-perfect images (a stand-in model)."""

import numpy as np
import pandas as pd
import pytest
import torch
import torch.nn.functional as F
from torch import nn

from sunkit.errors import ModelError
from sunkit.io import (
    Capture,
    Intrinsics,
    LabelInstance,
    rasterize_labels,
    read_labels,
    read_samples,
    write_capture,
)
from sunkit.seg.letterbox import (
    boxes_to_letterbox,
    letterbox,
    letterbox_params,
    points_from_letterbox,
    points_to_letterbox,
    scale_boxes,
)
from sunkit.seg.predict import Predictor, load_predictor, resample_logits, segment_samples

H, W = 96, 128


def test_letterbox_pads_and_scales_exactly():
    # 2x2 blocks of constant colour shrink by exactly 1/2 under bilinear resizing
    rng = np.random.default_rng(0)
    blocks = rng.integers(0, 255, (40, 64, 3), dtype=np.uint8)
    img = np.repeat(np.repeat(blocks, 2, 0), 2, 1)  # (80, 128, 3)
    out, ratio, pad = letterbox(img, (64, 64))
    assert out.shape == (64, 64, 3) and ratio == (0.5, 0.5) and pad == (0.0, 12.0)
    np.testing.assert_array_equal(out[12:52], blocks)
    assert (out[:12] == 114).all() and (out[52:] == 114).all()


def test_letterbox_auto_pads_to_stride_multiple():
    out, ratio, pad = letterbox(np.zeros((50, 70, 3), np.uint8), (320, 320), auto=True)
    assert out.shape[0] % 32 == 0 and out.shape[1] == 320
    (uh, uw), _, (top, bottom, left, right) = letterbox_params((50, 70), (320, 320), auto=True)
    assert (uh + top + bottom, uw + left + right) == out.shape[:2] and pad == (float(left), float(top))


def test_letterbox_no_scaleup_keeps_small_image():
    out, ratio, pad = letterbox(np.full((20, 30, 3), 7, np.uint8), (64, 64), scaleup=False)
    assert ratio == (1.0, 1.0) and pad == (17.0, 22.0)
    assert (out[22:42, 17:47] == 7).all()


def test_letterbox_inverse_mapping_round_trip():
    _, ratio, pad = letterbox(np.zeros((50, 70, 3), np.uint8), (64, 64))
    pts = np.array([[0.0, 0.0], [70.0, 50.0], [12.3, 45.6]])
    np.testing.assert_allclose(points_from_letterbox(points_to_letterbox(pts, ratio, pad), ratio, pad), pts, atol=1e-12)
    boxes = np.array([[1.5, 2.5, 60.0, 49.0]])
    back = scale_boxes(boxes_to_letterbox(boxes, ratio, pad), ratio, pad, (50, 70))
    np.testing.assert_allclose(back, boxes, atol=1e-12)
    # the image's corners land on the content corners of the canvas
    np.testing.assert_allclose(points_to_letterbox(pts[:2], ratio, pad), [[0.0, pad[1]], [64.0, 64.0 - pad[1]]], atol=1e-9)


def test_resample_logits_linear_function_exact():
    # logits linear in the original coordinates are reproduced exactly by bilinear resampling
    h0, w0 = 50, 70
    _, ratio, pad = letterbox(np.zeros((h0, w0, 3), np.uint8), (64, 64))
    jj, ii = np.meshgrid(np.arange(16), np.arange(16))
    x_orig = (4 * (jj + 0.5) - pad[0]) / ratio[0]
    y_orig = (4 * (ii + 0.5) - pad[1]) / ratio[1]
    x_line, y_line = 33.3, 21.7
    logits = torch.tensor(np.stack([x_line - x_orig, y_line - y_orig]), dtype=torch.float64)
    out = resample_logits(logits, ratio, pad, (h0, w0)).numpy()
    cx = np.arange(w0) + 0.5
    cy = np.arange(h0) + 0.5
    np.testing.assert_array_equal(out[0] > 0, np.broadcast_to(cx < x_line, (h0, w0)))
    np.testing.assert_array_equal(out[1] > 0, np.broadcast_to((cy < y_line)[:, None], (h0, w0)))
    np.testing.assert_allclose(out[0][:, 5:-5], np.broadcast_to(x_line - cx[5:-5], (h0, w0 - 10)), atol=1e-9)


class ColourModel(nn.Module):
    """Stand-in network: prototypes are the 4x4-pooled red / green / blue indicators minus 1/2.

    ``dets`` are ``(box_xyxy_letterbox, model_class, score, proto_channel)``; each becomes one anchor
    whose mask coefficients select ``proto_channel``.
    """

    def __init__(self, dets, nc=2):
        super().__init__()
        self.dets = dets
        self.nc = nc
        self.dummy = nn.Parameter(torch.zeros(1))

    def forward(self, x):
        b, _, h, w = x.shape
        proto = torch.zeros(b, 32, h // 4, w // 4)
        proto[:, :3] = 10 * (F.avg_pool2d((x > 0.5).float(), 4) - 0.5)
        cols = []
        for (x1, y1, x2, y2), cls, score, ch in self.dets:
            col = torch.zeros(4 + self.nc + 32)
            col[:4] = torch.tensor([(x1 + x2) / 2, (y1 + y2) / 2, x2 - x1, y2 - y1])
            col[4 + cls] = score
            col[4 + self.nc + ch] = 1.0
            cols.append(col)
        preds = torch.stack(cols, 1)[None].repeat(b, 1, 1)
        return preds, proto


def _scene():
    """Label-perfect image: a red disc (class 0) and a green band of two fragments (class 1)."""
    t = np.linspace(0, 2 * np.pi, 96, endpoint=False)
    disc = np.stack([50 + 20 * np.cos(t), 44 + 20 * np.sin(t)], 1) / [W, H]
    band_a = np.array([[80, 30], [120, 30], [120, 42], [80, 42]], float) / [W, H]
    band_b = np.array([[80, 50], [120, 50], [120, 62], [80, 62]], float) / [W, H]
    labels = [LabelInstance(0, disc), LabelInstance(1, band_a), LabelInstance(1, band_b)]
    gt = rasterize_labels(labels, H, W)
    color = np.zeros((H, W, 3), np.uint8)
    color[gt[0]] = (255, 0, 0)
    color[gt[1]] = (0, 255, 0)
    return color, gt, labels


def _predictor(imgsz=128, extra=(), **kw):
    _, ratio, pad = letterbox(np.zeros((H, W, 3), np.uint8), (imgsz, imgsz), auto=False)
    box0 = boxes_to_letterbox(np.array([[28.0, 22.0, 72.0, 66.0]]), ratio, pad)[0].tolist()
    box1 = boxes_to_letterbox(np.array([[78.0, 28.0, 122.0, 64.0]]), ratio, pad)[0].tolist()
    dets = [(box0, 0, 0.9, 0), (box1, 1, 0.8, 1), *extra]
    return Predictor(ColourModel(dets), imgsz=imgsz, auto=False, **kw), ratio, pad


def _iou(a, b):
    return (a & b).sum() / (a | b).sum()


def test_predictor_recovers_label_masks_at_original_resolution():
    color, gt, _ = _scene()
    pred, _, _ = _predictor()
    res = pred.predict(color)
    assert res.masks.shape == (2, H, W) and res.masks.dtype == bool
    assert _iou(res.masks[0], gt[0]) > 0.97 and _iou(res.masks[1], gt[1]) > 0.97
    # the disc diameter (40 px) survives to within a pixel
    cols = np.nonzero(res.masks[0].any(0))[0]
    assert abs((cols[-1] - cols[0] + 1) - 40) <= 1
    np.testing.assert_allclose(res.boxes[0], [28.0, 22.0, 72.0, 66.0], atol=1e-4)
    assert res.classes.tolist() == [0, 1] and res.scores.tolist() == pytest.approx([0.9, 0.8])


def test_predictor_polygons_round_trip():
    color, gt, _ = _scene()
    pred, _, _ = _predictor()
    res = pred.predict(color)
    inst = res.to_label_instances()
    assert [i.cls for i in inst] == [0, 1, 1]  # the band keeps its two fragments
    assert all(i.conf is not None for i in inst) and inst[0].conf == pytest.approx(0.9)
    back = rasterize_labels(inst, H, W)
    assert _iou(back[0], res.masks[0]) > 0.98 and _iou(back[1], res.masks[1]) > 0.98


def test_predictor_conf_filters_low_scores_and_box_crops():
    color, _, _ = _scene()
    # a 0.1-score detection of the red channel over the whole image must not appear
    pred, ratio, pad = _predictor(extra=[([0.0, 0.0, 128.0, 128.0], 0, 0.1, 0)])
    res = pred.predict(color)
    assert res.scores.min() > 0.25 and len(res.scores) == 2
    # a detection whose box misses its channel's region has an empty mask and is dropped
    corner = boxes_to_letterbox(np.array([[0.0, 0.0, 10.0, 10.0]]), ratio, pad)[0].tolist()
    pred, _, _ = _predictor(extra=[(corner, 0, 0.5, 0)])
    assert len(pred.predict(color).scores) == 2


def test_predictor_merge_union_vs_best():
    color, _, _ = _scene()
    _, ratio, pad = letterbox(np.zeros((H, W, 3), np.uint8), (128, 128))
    # a second class-0 detection of the green region (a false positive elsewhere)
    fp = (boxes_to_letterbox(np.array([[78.0, 28.0, 122.0, 64.0]]), ratio, pad)[0].tolist(), 0, 0.5, 1)
    best = _predictor(extra=[fp])[0].predict(color)
    union = _predictor(extra=[fp], merge="union")[0].predict(color)
    assert best.masks[0].sum() < union.masks[0].sum()
    np.testing.assert_array_equal(union.masks[0], best.instance_masks[0] | best.instance_masks[2])


def test_predictor_class_mapping_for_single_task_model():
    color, gt, _ = _scene()
    _, ratio, pad = letterbox(np.zeros((H, W, 3), np.uint8), (128, 128))
    box1 = boxes_to_letterbox(np.array([[78.0, 28.0, 122.0, 64.0]]), ratio, pad)[0].tolist()
    pred = Predictor(ColourModel([(box1, 0, 0.8, 1)], nc=1), imgsz=128, auto=False, classes=[1])
    res = pred.predict(color)
    assert not res.masks[0].any() and _iou(res.masks[1], gt[1]) > 0.97


def test_predictor_no_detection_gives_empty_masks():
    color, _, _ = _scene()
    pred = Predictor(ColourModel([([0.0, 0.0, 10.0, 10.0], 0, 0.01, 0)]), imgsz=128)
    res = pred.predict(color)
    assert res.masks.shape == (2, H, W) and not res.masks.any()
    assert res.to_label_instances() == [] and res.boxes.shape == (0, 4)


def test_segment_samples_writes_predictions_and_manifest(tmp_path):
    color, _, _ = _scene()
    data = tmp_path / "data"
    data.mkdir()
    intr = Intrinsics(width=W, height=H, fx=100.0, fy=100.0, cx=64.0, cy=48.0)
    depth = np.full((H, W), 500, np.uint16)
    rows = []
    for pid in ("p1", "p2"):
        write_capture(Capture(color, depth, intr), data / f"{pid}_c.png", data / f"{pid}_d.png", data / f"{pid}.json")
        rows.append({"plant_id": pid, "view": "front", "color": f"{pid}_c.png", "depth": f"{pid}_d.png",
                     "intrinsics": f"{pid}.json", "labels": "", "split": "test", "note": pid})
    rows.append({"plant_id": "p3", "view": "front", "color": "missing.png", "depth": "p1_d.png",
                 "intrinsics": "p1.json", "labels": "", "split": "test", "note": "x"})
    pd.DataFrame(rows).to_csv(data / "samples.csv", index=False)
    pred, _, _ = _predictor()
    out = segment_samples(data / "samples.csv", tmp_path / "seg", predictor=pred, progress=False)
    assert out == tmp_path / "seg" / "samples.csv"
    df = read_samples(out)
    assert df["color"].tolist()[:2] == [str(data / "p1_c.png"), str(data / "p2_c.png")]
    assert df["note"].tolist() == ["p1", "p2", "x"]
    labels = read_labels(df["labels"][0])
    assert [i.cls for i in labels] == [0, 1, 1] and labels[0].conf == pytest.approx(0.9)
    assert df["labels"][2] == "" and "missing.png" in df["segment_error"][2]
    assert (tmp_path / "seg" / "provenance.json").is_file()


def test_load_predictor_missing_weights_raises(tmp_path):
    with pytest.raises(ModelError, match="nope.pt: segmentation weights not found"):
        load_predictor(tmp_path / "nope.pt")


def test_masks_in_boxes_equals_full_resample_then_crop():
    from sunkit.seg.predict import crop_to_boxes, masks_in_boxes

    g = torch.Generator().manual_seed(3)
    _, ratio, pad = letterbox(np.zeros((50, 70, 3), np.uint8), (64, 64))
    logits = torch.randn(3, 16, 16, generator=g, dtype=torch.float64)
    boxes = torch.tensor([[3.2, 4.7, 40.1, 30.5], [0.0, 0.0, 70.0, 50.0], [60.0, 45.0, 61.0, 45.2]], dtype=torch.float64)
    full = crop_to_boxes(resample_logits(logits, ratio, pad, (50, 70)), boxes) > 0
    np.testing.assert_array_equal(masks_in_boxes(logits, boxes, ratio, pad, (50, 70)), full.numpy())


def test_masks_in_boxes_thresholds_and_soft_probabilities_agree():
    from sunkit.seg.predict import crop_to_boxes, masks_in_boxes

    g = torch.Generator().manual_seed(4)
    _, ratio, pad = letterbox(np.zeros((50, 70, 3), np.uint8), (64, 64))
    logits = torch.randn(3, 16, 16, generator=g, dtype=torch.float64)
    boxes = torch.tensor([[3.2, 4.7, 40.1, 30.5], [0.0, 0.0, 70.0, 50.0], [60.0, 45.0, 61.0, 45.2]], dtype=torch.float64)
    prob = torch.sigmoid(resample_logits(logits, ratio, pad, (50, 70)))
    thr = np.array([0.3, 0.7, 0.5])
    full = crop_to_boxes((prob > torch.tensor(thr)[:, None, None]).double(), boxes) > 0
    out, soft = masks_in_boxes(logits, boxes, ratio, pad, (50, 70), thresholds=thr, soft=[0, 1, 2])
    np.testing.assert_array_equal(out, full.numpy())
    assert sorted(soft) == [0, 1]  # the third box holds no pixel centre
    r0, c0, p = soft[1]
    assert (r0, c0, p.shape) == (0, 0, (50, 70)) and p.dtype == np.float32
    np.testing.assert_allclose(p, prob[1].numpy(), atol=1e-6)
    r0, c0, p = soft[0]
    assert (r0, c0) == (5, 3)
    np.testing.assert_array_equal(p > thr[0], out[0][r0:r0 + p.shape[0], c0:c0 + p.shape[1]])
    assert out[0].sum() == (p > thr[0]).sum()  # nothing outside the box


def test_guided_filter_snaps_blurred_mask_to_image_edge():
    from sunkit.seg.predict import guided_filter

    guide = np.zeros((40, 60, 3), np.uint8)
    guide[:, 27:] = 255  # image edge between columns 26 and 27
    ramp = np.clip((np.arange(60) - 20) / 16.0, 0, 1).astype(np.float32)  # 0.5 crossing at column 28
    out = guided_filter(guide, np.broadcast_to(ramp, (40, 60)).copy(), radius_px=6, eps=1e-4)
    assert (np.nonzero(out[20] > 0.5)[0][0]) == 27
    assert not (ramp > 0.5)[27]


def test_predictor_refine_classes_leaves_other_classes_unchanged():
    color, gt, _ = _scene()
    plain = _predictor()[0].predict(color)
    refined = _predictor(refine_classes=(0,))[0].predict(color)
    np.testing.assert_array_equal(refined.masks[1], plain.masks[1])
    assert _iou(refined.masks[0], gt[0]) >= _iou(plain.masks[0], gt[0]) - 0.01
