"""sunkit.seg.predict: PredictConfig, the predictor round trip on label-perfect images (a stand-in
model) and load_predictor."""

import numpy as np
import pytest
import torch
import torch.nn.functional as F
from torch import nn

from sunkit.errors import ModelError, ValidationError
from sunkit.io import LabelInstance, rasterize_labels
from sunkit.seg.letterbox import boxes_to_letterbox, letterbox
from sunkit.seg.predict import Predictor, load_predictor
from sunkit.seg.predict_config import PredictConfig

#: The reference settings (no test-time flip, every mask at probability 0.5) the stand-in models assume.
REFERENCE = PredictConfig(flip_tta=False, mask_threshold=0.5)

H, W = 96, 128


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
    return Predictor(ColourModel(dets), REFERENCE.replace(imgsz=imgsz, auto=False, **kw)), ratio, pad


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
    pred = Predictor(ColourModel([(box1, 0, 0.8, 1)], nc=1), REFERENCE.replace(imgsz=128, auto=False, classes=[1]))
    res = pred.predict(color)
    assert not res.masks[0].any() and _iou(res.masks[1], gt[1]) > 0.97


def test_predictor_no_detection_gives_empty_masks():
    color, _, _ = _scene()
    pred = Predictor(ColourModel([([0.0, 0.0, 10.0, 10.0], 0, 0.01, 0)]), REFERENCE.replace(imgsz=128))
    res = pred.predict(color)
    assert res.masks.shape == (2, H, W) and not res.masks.any()
    assert res.to_label_instances() == [] and res.boxes.shape == (0, 4)


def test_load_predictor_missing_weights_raises(tmp_path):
    with pytest.raises(ModelError, match="nope.pt: segmentation weights not found"):
        load_predictor(tmp_path / "nope.pt")


def test_predictor_refine_classes_leaves_other_classes_unchanged():
    color, gt, _ = _scene()
    plain = _predictor()[0].predict(color)
    refined = _predictor(refine_classes=(0,))[0].predict(color)
    np.testing.assert_array_equal(refined.masks[1], plain.masks[1])
    assert _iou(refined.masks[0], gt[0]) >= _iou(plain.masks[0], gt[0]) - 0.01


def test_predict_config_defaults_are_the_deployed_settings_and_validate():
    cfg = PredictConfig()
    assert cfg.flip_tta is True and cfg.mask_threshold == (0.5, 0.6) and cfg.refiner == "auto"
    assert (cfg.imgsz, cfg.zoom, cfg.conf, cfg.iou, cfg.max_det, cfg.merge) == (None, None, 0.25, 0.7, 300, "best")
    with pytest.raises(ValidationError, match="merge"):
        PredictConfig(merge="mean")
    with pytest.raises(ValidationError, match="imgsz"):
        PredictConfig(imgsz=100)
    with pytest.raises(ValidationError, match="conf"):
        PredictConfig(conf=1.5)
    with pytest.raises(ValidationError, match="imgsz"):
        cfg.replace(imgsz=31)  # replace validates again
    with pytest.raises(AttributeError):
        cfg.conf = 0.5  # frozen


def test_predict_config_to_dict_is_json_ready_and_whole():
    import dataclasses
    import json

    d = PredictConfig(refine_classes=[0], classes=[1], mask_threshold=0.4).to_dict()
    assert set(d) == {f.name for f in dataclasses.fields(PredictConfig)}
    assert d["mask_threshold"] == [0.4, 0.4] and d["refine_classes"] == [0] and d["classes"] == [1]
    assert json.loads(json.dumps(d)) == d


def test_predictor_config_records_what_it_runs_with():
    pred = Predictor(ColourModel([]), PredictConfig())
    assert pred.config.imgsz == 640 and pred.config.zoom is False and pred.config.refiner is None


def test_centre_look_pass_is_the_middle_of_the_image_at_twice_the_scale(monkeypatch):
    from types import SimpleNamespace

    from sunkit.seg.result import SegResult

    pred, _, _ = _predictor(zoom=True)
    color, _, _ = _scene()
    seen_shapes = []

    def fake_run(img, conf=None, *, with_probs=False):
        seen_shapes.append(img.shape[:2])
        h, w = img.shape[:2]
        inst = np.zeros((2, h, w), bool)
        inst[0, 10:20, 10:20] = True
        inst[1, 10:20, w - 10:] = True
        boxes = np.array([[10, 10, 20, 20], [w - 10, 10, w, 20]], float)  # the second one cut by the right border
        return SimpleNamespace(result=SegResult.from_detections(inst, boxes, np.array([0.9, 0.8]),
                                                                np.array([0, 1]), 2, "best"))

    monkeypatch.setattr(pred, "_run", fake_run)
    look = pred.centre_look_pass(color)
    # a 64 px square around the centre of the 96 x 128 image; the detection its border cuts is dropped
    assert seen_shapes == [(64, 64)]
    assert look.boxes.tolist() == [[42, 26, 52, 36]] and look.masks.shape == (2, H, W)
    assert look.masks[0, 26:36, 42:52].all() and look.masks[0].sum() == 100
