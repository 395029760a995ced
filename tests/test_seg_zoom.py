"""Two-pass (zoom) segmentation: the zoom training samples, the predictor's second pass and the
full-resolution validation of a predictor."""

import numpy as np
import pandas as pd
import pytest
import torch
import torch.nn.functional as F
from torch import nn

from sunkit.errors import ValidationError
from sunkit.io import Capture, Intrinsics, LabelInstance, rasterize_labels, write_capture, write_labels
from sunkit.seg.augment import AugmentConfig, zoom_sample
from sunkit.seg.predict import Predictor
from sunkit.seg.predict_config import PredictConfig
from sunkit.seg.result import SegResult
from sunkit.seg.train_config import TrainConfig
from sunkit.seg.val import validate_predictor

#: The reference settings (no test-time flip, every mask at probability 0.5) the stand-in models assume.
REFERENCE = PredictConfig(flip_tta=False, mask_threshold=0.5)

H0, W0 = 480, 640


def _square(x0, y0, x1, y1):
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], float)


def test_zoom_sample_frames_the_instances_and_rasterises_exactly():
    img = np.zeros((H0, W0, 3), np.uint8)
    img[200:260, 300:380] = 255  # the instance, 80 x 60 px
    polys = [[_square(300, 200, 380, 260)]]
    rng = np.random.default_rng(0)
    out, cls, masks = zoom_sample(img, np.array([0]), polys, 160, rng, margin=(2.0, 2.0), jitter=0.0)
    assert out.shape == (160, 160, 3) and masks.shape == (1, 160, 160) and cls.tolist() == [0]
    # crop side 160 px (2 x the long side): the 80 px instance fills half the output, centred
    cols = np.flatnonzero(masks[0].any(0))
    rows = np.flatnonzero(masks[0].any(1))
    assert (cols[0], cols[-1] + 1, rows[0], rows[-1] + 1) == (40, 120, 50, 110)
    # the mask lies on the bright pixels, with nothing outside
    assert (out[masks[0]] == 255).all() and (out[~masks[0]] == 0).all()
    # the same generator state gives the same sample
    a = zoom_sample(img, np.array([0]), polys, 160, np.random.default_rng(3))
    b = zoom_sample(img, np.array([0]), polys, 160, np.random.default_rng(3))
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[2], b[2])


def test_zoom_sample_without_instances_letterboxes():
    img = np.full((H0, W0, 3), 7, np.uint8)
    out, cls, masks = zoom_sample(img, np.zeros(0, np.int64), [], 64, np.random.default_rng(0))
    assert out.shape == (64, 64, 3) and len(cls) == 0 and masks.shape == (0, 64, 64)


def test_train_config_rejects_bad_zoom_fields():
    with pytest.raises(ValidationError, match="zoom"):
        TrainConfig(data="x.csv", augment=AugmentConfig(zoom=1.5)).validate()
    with pytest.raises(ValidationError, match="zoom_min"):
        TrainConfig(data="x.csv", augment=AugmentConfig(zoom=0.5, zoom_min=2.0, zoom_max=1.5)).validate()
    assert TrainConfig().augment == AugmentConfig()


def _result(boxes, classes, scores, shape=(40, 40)):
    n = len(boxes)
    inst = np.zeros((n, *shape), bool)
    for k, (x1, y1, x2, y2) in enumerate(boxes):
        inst[k, int(y1) : int(y2), int(x1) : int(x2)] = True
    masks = np.zeros((2, *shape), bool)
    for c in (0, 1):
        idx = [k for k in range(n) if classes[k] == c]
        if idx:
            masks[c] = inst[idx[0]]
    return SegResult(masks, np.array(boxes, float).reshape(-1, 4), np.array(scores, float),
                     np.array(classes, np.int64), inst)


class ContentModel(nn.Module):
    """Stand-in network that finds its boxes in the input: red pixels are class 0, green class 1.

    Prototypes are the 4x4-pooled colour indicators minus 1/2, so a region narrower than half a
    prototype cell vanishes from the masks, as a thin rim does from a real model at low resolution.
    """

    def __init__(self):
        super().__init__()
        self.dummy = nn.Parameter(torch.zeros(1))

    def forward(self, x):
        b, _, h, w = x.shape
        red = (x[:, 0] > 0.5) & (x[:, 1] < 0.5)
        green = (x[:, 1] > 0.5) & (x[:, 0] < 0.5)
        proto = torch.zeros(b, 32, h // 4, w // 4)
        proto[:, 0] = 10 * (F.avg_pool2d(red[:, None].float(), 4)[:, 0] - 0.5)
        proto[:, 1] = 10 * (F.avg_pool2d(green[:, None].float(), 4)[:, 0] - 0.5)
        per_image = []
        for i in range(b):  # each image of the batch on its own (an image and its mirror come as one)
            cols = []
            for cls, ind in ((0, red[i]), (1, green[i])):
                col = torch.zeros(4 + 2 + 32)
                ys, xs = torch.nonzero(ind, as_tuple=True)
                if len(xs):
                    x1, y1, x2, y2 = xs.min().item(), ys.min().item(), xs.max().item() + 1, ys.max().item() + 1
                    col[:4] = torch.tensor([(x1 + x2) / 2, (y1 + y2) / 2, x2 - x1, y2 - y1], dtype=torch.float32)
                    col[4 + cls] = 0.9 - 0.1 * cls
                    col[6 + cls] = 1.0
                cols.append(col)
            per_image.append(torch.stack(cols, 1))
        return torch.stack(per_image), proto


def _thin_rim_scene():
    """A 640x480 image: a red disc of radius 40 px over a green rim band only 8 px high."""
    t = np.linspace(0, 2 * np.pi, 128, endpoint=False)
    disc = np.stack([300 + 40 * np.cos(t), 236 + 40 * np.sin(t)], 1) / [W0, H0]
    band = _square(262, 278, 338, 286) / [W0, H0]
    labels = [LabelInstance(0, disc), LabelInstance(1, band)]
    gt = rasterize_labels(labels, H0, W0)
    color = np.zeros((H0, W0, 3), np.uint8)
    color[gt[0]] = (255, 0, 0)
    color[gt[1]] = (0, 255, 0)
    return color, gt, labels


def _iou(a, b):
    return (a & b).sum() / max((a | b).sum(), 1)


def test_zoom_pass_recovers_a_rim_that_one_pass_loses():
    color, gt, _ = _thin_rim_scene()
    one = Predictor(ContentModel(), REFERENCE.replace(imgsz=128)).predict(color)
    two = Predictor(ContentModel(), REFERENCE.replace(imgsz=128, zoom=True)).predict(color)
    # one pass: the 8 px band is 1.6 px in the 128 px letterbox, under half a prototype cell
    assert not one.masks[1].any()
    assert _iou(two.masks[1], gt[1]) > 0.6
    assert _iou(two.masks[0], gt[0]) > max(0.9, _iou(one.masks[0], gt[0]))
    # boxes come back in original pixels
    np.testing.assert_allclose(two.boxes[two.classes == 1][0], [262, 278, 338, 286], atol=1.5)


def test_zoom_predictor_without_detection_returns_the_empty_first_pass():
    res = Predictor(ContentModel(), REFERENCE.replace(imgsz=128, zoom=True)).predict(np.zeros((H0, W0, 3), np.uint8))
    assert len(res.scores) == 0 and not res.masks.any()


def test_predictor_rejects_a_zoom_margin_below_one():
    with pytest.raises(ValidationError, match="zoom_margin"):
        Predictor(ContentModel(), REFERENCE.replace(imgsz=128, zoom=True, zoom_margin=0.5))


def _write_scene(root):
    root.mkdir(parents=True, exist_ok=True)
    color, _, labels = _thin_rim_scene()
    intr = Intrinsics(width=W0, height=H0, fx=600.0, fy=600.0, cx=W0 / 2, cy=H0 / 2)
    write_capture(Capture(color, np.full((H0, W0), 500, np.uint16), intr), root / "c.png", root / "d.png",
                  root / "i.json")
    write_labels(root / "l.txt", labels)
    pd.DataFrame([{"plant_id": "p0", "view": "side", "color": "c.png", "depth": "d.png", "intrinsics": "i.json",
                   "labels": "l.txt", "split": "val"}]).to_csv(root / "samples.csv", index=False)
    return root / "samples.csv"


def test_validate_predictor_scores_full_resolution_masks(tmp_path):
    csv = _write_scene(tmp_path / "scene")
    one = validate_predictor(Predictor(ContentModel(), REFERENCE.replace(imgsz=128, conf=0.001)), csv)
    two = validate_predictor(Predictor(ContentModel(), REFERENCE.replace(imgsz=128, conf=0.001, zoom=True)), csv)
    assert one["n_images"] == 1 and one["n_instances"] == 2
    assert two["mask_map50_disc_surface"] == pytest.approx(0.995) and two["mask_map50_disc_edge"] == pytest.approx(0.995)
    # one pass: the rim's mask is empty, so the predictor drops that detection altogether
    assert one["mask_map50_disc_edge"] == 0.0 and one["box_map50_disc_edge"] == 0.0
    with pytest.raises(ValidationError, match="no labelled rows"):
        validate_predictor(Predictor(ContentModel(), REFERENCE.replace(imgsz=128)), csv, split="train")


class FirstPassOnlyModel(ContentModel):
    """Finds the regions in the whole 640x480 image (its letterbox has padding rows) but nothing in
    the square crop of the second pass."""

    def forward(self, x):
        preds, proto = super().forward(x)
        if x.shape[2] == x.shape[3]:
            preds = preds.clone()
            preds[:, 4:6] = 0.0
        return preds, proto


def test_zoom_predictor_falls_back_to_the_first_pass_when_the_crop_finds_nothing():
    color, gt, _ = _thin_rim_scene()
    res = Predictor(FirstPassOnlyModel(), REFERENCE.replace(imgsz=128, zoom=True)).predict(color)
    one = Predictor(FirstPassOnlyModel(), REFERENCE.replace(imgsz=128)).predict(color)
    assert len(res.scores) and np.array_equal(res.masks, one.masks)


class WeakFirstPassModel(ContentModel):
    """Scores the regions 0.1 in the whole 640x480 image (letterbox with padding rows) and as
    usual in the square crop: a head found only weakly until it is magnified."""

    def __init__(self, crop_finds: bool = True):
        super().__init__()
        self.crop_finds = crop_finds

    def forward(self, x):
        preds, proto = super().forward(x)
        preds = preds.clone()
        if x.shape[2] != x.shape[3]:
            preds[:, 4:6] = preds[:, 4:6].clamp(max=0.1)
        elif not self.crop_finds:
            preds[:, 4:6] = 0.0
        return preds, proto


def test_zoom_first_pass_places_the_crop_from_weak_detections_but_returns_only_confident_ones():
    color, gt, _ = _thin_rim_scene()
    res = Predictor(WeakFirstPassModel(), REFERENCE.replace(imgsz=128, conf=0.25, zoom=True)).predict(color)
    assert sorted(res.classes.tolist()) == [0, 1] and (res.scores > 0.25).all()
    assert _iou(res.masks[1], gt[1]) > 0.6
    # with the crop threshold at conf, the weak head is never magnified
    off = Predictor(WeakFirstPassModel(), REFERENCE.replace(imgsz=128, conf=0.25, zoom=True, zoom_conf=0.25)).predict(color)
    assert len(off.scores) == 0 and not off.masks.any()
    # the crop finds nothing: the weak first-pass detections stay below conf, so nothing is returned
    none = Predictor(WeakFirstPassModel(crop_finds=False), REFERENCE.replace(imgsz=128, conf=0.25, zoom=True)).predict(color)
    assert len(none.scores) == 0 and not none.masks.any()
    low = Predictor(WeakFirstPassModel(crop_finds=False), REFERENCE.replace(imgsz=128, conf=0.05, zoom=True)).predict(color)
    assert low.classes.tolist() == [0] and low.masks[0].any()  # the thin rim is lost in one pass
    with pytest.raises(ValidationError, match="zoom_conf"):
        Predictor(ContentModel(), REFERENCE.replace(imgsz=128, zoom=True, zoom_conf=1.5))


def test_validate_predictor_groups_the_metrics_by_view(tmp_path):
    csv = _write_scene(tmp_path / "scene")
    df = pd.read_csv(csv)
    blank = np.zeros((H0, W0, 3), np.uint8)  # a second capture in which the model finds nothing
    intr = Intrinsics(width=W0, height=H0, fx=600.0, fy=600.0, cx=W0 / 2, cy=H0 / 2)
    write_capture(Capture(blank, np.full((H0, W0), 500, np.uint16), intr), tmp_path / "scene" / "c2.png",
                  tmp_path / "scene" / "d2.png", tmp_path / "scene" / "i2.json")
    front = df.iloc[0].to_dict() | {"view": "front", "color": "c2.png", "depth": "d2.png", "intrinsics": "i2.json"}
    pd.concat([df, pd.DataFrame([front])]).to_csv(csv, index=False)
    pred = Predictor(ContentModel(), REFERENCE.replace(imgsz=128, conf=0.001, zoom=True))
    every, by_view = validate_predictor(pred, csv, by="view")
    assert sorted(by_view) == ["front", "side"] and every == validate_predictor(pred, csv)
    assert by_view["side"]["mask_map50_disc_edge"] == pytest.approx(0.995) and by_view["side"]["n_images"] == 1
    assert by_view["front"]["mask_map50_disc_edge"] == 0.0 and by_view["front"]["mask_R_disc_surface"] == 0.0
    assert 0.0 < every["mask_map50_disc_edge"] < 0.995  # half of the instances found
    with pytest.raises(ValidationError, match="no column 'camera'"):
        validate_predictor(pred, csv, by="camera")


def test_predictor_rejects_bad_mask_thresholds():
    for bad in (0.0, 1.0, (0.5, 0.5, 0.5), (1.2,), (), float("nan")):
        with pytest.raises(ValidationError, match="mask_threshold"):
            Predictor(ContentModel(), REFERENCE.replace(imgsz=128, mask_threshold=bad))
    # one value, as a float or a one-element sequence (a repeated CLI option given once), is every class's
    assert Predictor(ContentModel(), REFERENCE.replace(imgsz=128, mask_threshold=(0.4,))).config.mask_threshold == (0.4, 0.4)
    assert Predictor(ContentModel(), REFERENCE.replace(imgsz=128, mask_threshold=0.4)).config.mask_threshold == (0.4, 0.4)


class SurfaceOnlyModel(ContentModel):
    """The two-class stand-in that never finds the edge (its class-1 score is 0)."""

    def forward(self, x):
        preds, proto = super().forward(x)
        preds[:, 4 + 1] = 0.0
        return preds, proto


class EdgeOnlyModel(nn.Module):
    """A single-task (one class) stand-in: green pixels are its only class, the disc edge."""

    def __init__(self):
        super().__init__()
        self.two = ContentModel()

    def forward(self, x):
        preds, proto = self.two(x)
        keep = torch.cat([torch.arange(4), torch.tensor([5]), torch.arange(6, 38)])
        return preds[:, keep][:, :, 1:2], proto  # the green anchor, its class-1 score as the only class


def test_edge_model_gives_the_disc_edge_of_the_zoom_crop_except_in_front_views():
    color, gt, _ = _thin_rim_scene()
    cfg = REFERENCE.replace(imgsz=128, zoom=True)
    edge = Predictor(EdgeOnlyModel(), REFERENCE.replace(imgsz=128, classes=(1,)))
    alone = Predictor(SurfaceOnlyModel(), cfg).predict(color)
    assert not alone.masks[1].any()
    both = Predictor(SurfaceOnlyModel(), cfg, edge=edge)
    side = both.predict(color, view="side")
    assert _iou(side.masks[1], gt[1]) > 0.6  # the edge model's mask, placed back into the image
    np.testing.assert_array_equal(side.masks[0], alone.masks[0])  # the disc surface is the main model's
    assert list(side.scores) == sorted(side.scores, reverse=True)
    front = both.predict(color, view="front")
    np.testing.assert_array_equal(front.masks, alone.masks)
    assert both.config.edge_weights == "in memory"


def test_edge_model_over_several_crops_fuses_them_in_the_zoom_crops_pixels():
    color, gt, _ = _thin_rim_scene()
    edge = Predictor(EdgeOnlyModel(), REFERENCE.replace(imgsz=128, classes=(1,)))
    one = Predictor(SurfaceOnlyModel(), REFERENCE.replace(imgsz=128, zoom=True), edge=edge)
    three = Predictor(SurfaceOnlyModel(), REFERENCE.replace(imgsz=128, zoom=True, edge_crop_scales=(1.1, 1.0, 0.9)),
                      edge=edge)
    assert three.config.edge_crop_scales == (0.9, 1.0, 1.1)
    a, b = one.predict(color, view="side"), three.predict(color, view="side")
    assert _iou(b.masks[1], gt[1]) > 0.6 and _iou(b.masks[1], a.masks[1]) > 0.8  # the same band, placed alike
    np.testing.assert_array_equal(b.masks[0], a.masks[0])  # the disc surface is untouched
    assert list(b.scores) == sorted(b.scores, reverse=True)
    np.testing.assert_array_equal(three.predict(color, view="front").masks, one.predict(color, view="front").masks)


def test_edge_model_over_several_crops_kept_apart_for_the_median():
    color, gt, _ = _thin_rim_scene()
    edge = Predictor(EdgeOnlyModel(), REFERENCE.replace(imgsz=128, classes=(1,)))
    one = Predictor(SurfaceOnlyModel(), REFERENCE.replace(imgsz=128, zoom=True), edge=edge).predict(color, view="side")
    cfg = REFERENCE.replace(imgsz=128, zoom=True, edge_crop_scales=(0.9, 1.0, 1.1), edge_crop_fusion="median",
                            edge_crop_flip=False)
    both = Predictor(SurfaceOnlyModel(), cfg, edge=edge)
    variants = []
    main = both.predict(color, view="side", variants=variants)
    np.testing.assert_array_equal(main.masks, one.masks)  # the zoom crop's own edge, as with one crop
    assert len(variants) == 2
    for v in variants:
        np.testing.assert_array_equal(v.masks[0], one.masks[0])  # the same disc surface
        assert _iou(v.masks[1], gt[1]) > 0.6 and v.masks.shape == one.masks.shape
    front = []
    both.predict(color, view="front", variants=front)
    assert front == []  # a front view's edge is not the edge model's


def test_edge_crop_scales_must_hold_the_zoom_crop():
    assert PredictConfig(edge_crop_scales=[1.0, 0.9, 1.0]).edge_crop_scales == (0.9, 1.0)
    for bad in ((0.9, 1.1), (1.0, 3.0)):
        with pytest.raises(ValidationError, match="edge_crop_scales"):
            PredictConfig(edge_crop_scales=bad)


def test_edge_model_needs_zoom_and_a_single_edge_class():
    edge = Predictor(EdgeOnlyModel(), REFERENCE.replace(imgsz=128, classes=(1,)))
    with pytest.raises(ValidationError, match="needs zoom"):
        Predictor(SurfaceOnlyModel(), REFERENCE.replace(imgsz=128), edge=edge)
    with pytest.raises(ValidationError, match="single-task disc-edge"):
        Predictor(SurfaceOnlyModel(), REFERENCE.replace(imgsz=128, zoom=True),
                  edge=Predictor(ContentModel(), REFERENCE.replace(imgsz=128)))


def test_further_zoom_margins_are_whole_zoom_passes_kept_for_the_median():
    color, gt, _ = _thin_rim_scene()
    edge = Predictor(EdgeOnlyModel(), REFERENCE.replace(imgsz=128, classes=(1,)))
    one = Predictor(SurfaceOnlyModel(), REFERENCE.replace(imgsz=128, zoom=True), edge=edge).predict(color, view="side")
    cfg = REFERENCE.replace(imgsz=128, zoom=True, zoom_margin_variants=(1.55, 1.3))
    three = Predictor(SurfaceOnlyModel(), cfg, edge=edge)
    assert three.config.zoom_margin_variants == (1.3, 1.55)
    variants = []
    main = three.predict(color, view="side", variants=variants)
    np.testing.assert_array_equal(main.masks, one.masks)  # the deployed margin's result, unchanged
    assert len(variants) == 2
    for v in variants:  # each its own zoom pass: both classes found again, placed alike
        assert v.masks.shape == one.masks.shape
        assert _iou(v.masks[0], one.masks[0]) > 0.8 and _iou(v.masks[1], gt[1]) > 0.6
    assert any((v.masks[0] != one.masks[0]).any() for v in variants)  # another crop, another disc mask
    front = []
    three.predict(color, view="front", variants=front)
    assert front == []  # a front view has no thickness to take the median of


def test_zoom_margin_variants_are_checked():
    for bad in ((1.4,), (0.9, 1.3)):
        with pytest.raises(ValidationError, match="zoom_margin_variants"):
            PredictConfig(zoom_margin_variants=bad)
    with pytest.raises(ValidationError, match="not with several edge_crop_scales"):
        PredictConfig(zoom_margin_variants=(1.3,), edge_crop_scales=(0.9, 1.0))


class ShiftedEdgeModel(EdgeOnlyModel):
    """The single-task stand-in with its band drawn one prototype cell (4 letterbox px) lower."""

    def forward(self, x):
        preds, proto = super().forward(x)
        preds = preds.clone()
        preds[:, 1] += 4.0  # the box's centre row, letterbox px
        proto = proto.clone()
        proto[:, 1] = torch.roll(proto[:, 1], shifts=1, dims=1)
        return preds, proto


def _rows(mask):
    return np.nonzero(mask)[0].mean()


def test_edge_with_main_averages_the_two_models_bands_on_the_zoom_crop():
    color, gt, _ = _thin_rim_scene()
    cfg = REFERENCE.replace(imgsz=128, zoom=True)
    shifted = Predictor(ShiftedEdgeModel(), REFERENCE.replace(imgsz=128, classes=(1,)))
    edge_alone = Predictor(ContentModel(), cfg, edge=shifted).predict(color, view="side")
    main_alone = Predictor(ContentModel(), cfg).predict(color, view="side")
    both = Predictor(ContentModel(), cfg.replace(edge_with_main=True), edge=shifted)
    got = both.predict(color, view="side")
    assert _rows(main_alone.masks[1]) < _rows(got.masks[1]) < _rows(edge_alone.masks[1])  # between the two
    assert not (got.masks[1] & ~(edge_alone.masks[1] | main_alone.masks[1])).any()
    np.testing.assert_array_equal(got.masks[0], main_alone.masks[0])  # the disc surface is the main model's
    np.testing.assert_array_equal(both.predict(color, view="front").masks, main_alone.masks)
    # a main model that finds no band leaves the edge model's alone
    lone = Predictor(SurfaceOnlyModel(), cfg.replace(edge_with_main=True), edge=shifted).predict(color, view="side")
    np.testing.assert_array_equal(lone.masks[1], Predictor(SurfaceOnlyModel(), cfg, edge=shifted).predict(
        color, view="side").masks[1])
    with pytest.raises(ValidationError, match="edge_with_main"):
        PredictConfig(edge_with_main=True, edge_crop_scales=(0.9, 1.0))
