"""The depth channel of an RGB + depth model: its encoding, the training data, the widened init and
the predictor that cuts the depth with the zoom crop."""

import cv2
import numpy as np
import pytest
import torch
from seg_train_helpers import make_dataset
from test_seg_zoom import REFERENCE, EdgeOnlyModel, SurfaceOnlyModel, _thin_rim_scene
from torch import nn

from sunkit.errors import ModelError, ValidationError
from sunkit.seg.augment import AugmentConfig
from sunkit.seg.data import SegDataset
from sunkit.seg.depth_channel import DEPTH_MM_PER_LEVEL, depth_reference_mm, encode_depth, with_depth
from sunkit.seg.letterbox import crop_square, letterbox
from sunkit.seg.predict import Predictor


def test_depth_is_encoded_relative_to_the_centre_at_two_mm_a_level():
    d = np.full((30, 30), 2000.0)  # background
    d[10:20, 10:20] = 600.0  # the head, in the central third
    d[0, 0] = 0.0  # no measurement
    d[0, 1] = 590.0
    assert depth_reference_mm(d) == 600.0
    lv = encode_depth(d)
    assert lv.dtype == np.uint8 and lv.shape == d.shape
    assert lv[15, 15] == 128 and lv[0, 0] == 0
    assert lv[0, 1] == 128 - round(10 / DEPTH_MM_PER_LEVEL)
    assert lv[29, 29] == 255  # far behind the head: saturated, never confused with "no depth"
    assert not encode_depth(np.zeros((8, 8))).any()  # no depth at all: all "no depth"


def test_with_depth_appends_the_channel_and_checks_the_shapes():
    rgb = np.zeros((6, 8, 3), np.uint8)
    out = with_depth(rgb, np.full((6, 8), 500.0))
    assert out.shape == (6, 8, 4) and (out[..., 3] == 128).all()
    with pytest.raises(ValidationError, match="does not match"):
        with_depth(rgb, np.zeros((8, 6)))


@pytest.fixture()
def depth_samples(tmp_path):
    csv = make_dataset(tmp_path / "d", n=3, n_val=0)
    for p in sorted((tmp_path / "d").glob("*_depth.png")):  # depth rising left to right, 400 to 654 mm
        h, w = cv2.imread(str(p), cv2.IMREAD_UNCHANGED).shape
        cv2.imwrite(str(p), np.tile(np.linspace(400, 654, w).astype(np.uint16), (h, 1)))
    return csv


def test_dataset_depth_channel_moves_with_the_image_and_not_with_the_colour(depth_samples):
    hyp = AugmentConfig(mosaic=0.0, scale=0.0, translate=0.0, fliplr=1.0, hsv_h=0.5, hsv_s=0.9, hsv_v=0.9)
    ds = SegDataset(depth_samples, imgsz=128, augment=True, hyp=hyp, cache=False, depth_channel=True)
    plain = SegDataset(depth_samples, imgsz=128, augment=False, cache=False, depth_channel=True)
    item, ref = ds[0], plain[0]
    assert item["img"].shape == (4, 128, 128) and ref["img"].shape == (4, 128, 128)
    # geometry: letterboxed, then mirrored; the colour jitter left the depth alone
    np.testing.assert_array_equal(item["img"][3], ref["img"][3][:, ::-1])
    assert not np.array_equal(item["img"][:3], ref["img"][:3][:, :, ::-1])
    # the letterbox pads the depth with "no depth", the colour with grey
    assert (ref["img"][3, 0] == 0).all() and (ref["img"][:3, 0] == 114).all()
    assert ref["img"][3, 64, 0] < ref["img"][3, 64, 127]  # nearer on the left
    with pytest.raises(ValidationError, match="zoom"):
        SegDataset(depth_samples, imgsz=128, hyp=AugmentConfig(zoom=0.5), cache=False, depth_channel=True)


def test_a_widened_init_keeps_the_three_channel_models_outputs():
    from sunkit.seg.model import build_model
    from sunkit.seg.train import _widen_input

    torch.manual_seed(0)
    m3 = build_model("mbla-yolo", num_classes=1).eval()
    m4 = build_model("mbla-yolo", num_classes=1, in_channels=4).eval()
    m4.load_state_dict(_widen_input(m3.state_dict(), m4.state_dict(), where="init.pt"))
    x = torch.rand(1, 3, 64, 64)
    with torch.no_grad():
        a, b = m3(x), m4(torch.cat([x, torch.rand(1, 1, 64, 64)], 1))
    torch.testing.assert_close(a[0], b[0])
    torch.testing.assert_close(a[1], b[1])
    with pytest.raises(ModelError, match="cannot drop its depth weights"):
        _widen_input(m4.state_dict(), m3.state_dict(), where="init.pt")
    with pytest.raises(ModelError, match="in_channels"):
        build_model("mbla-yolo", in_channels=1)
    from sunkit.seg.complexity import count_macs

    # the depth slice adds one input channel's worth of the first convolution, nothing else
    assert count_macs(m4, 64, 64) - count_macs(m3, 64, 64) == 16 * 9 * 32 * 32


class DepthEdgeModel(nn.Module):
    """The edge stand-in of the zoom tests, recording what it is given and reading the colour only."""

    def __init__(self):
        super().__init__()
        self.edge = EdgeOnlyModel()
        self.seen = []

    def forward(self, x):
        self.seen.append(x.clone())
        return self.edge(x[:, :3])


def test_predictor_cuts_the_depth_with_the_zoom_crop_for_a_depth_edge_model():
    color, gt, _ = _thin_rim_scene()
    depth = np.zeros(gt.shape[1:])
    depth[gt[0]] = 500.0
    depth[gt[1]] = 540.0  # the band 40 mm behind the disc: 20 levels above the head's
    cfg = REFERENCE.replace(imgsz=128, zoom=True)
    model = DepthEdgeModel()
    edge = Predictor(model, REFERENCE.replace(imgsz=128, classes=(1,)), in_channels=4)
    both = Predictor(SurfaceOnlyModel(), cfg, edge=edge)
    rgb_only = Predictor(SurfaceOnlyModel(), cfg, edge=Predictor(EdgeOnlyModel(), REFERENCE.replace(imgsz=128, classes=(1,))))
    assert both.needs_depth and not rgb_only.needs_depth
    with pytest.raises(ValidationError, match="depth_mm"):
        both.predict(color, view="side")
    side = both.predict(color, view="side", depth_mm=depth)
    np.testing.assert_array_equal(side.masks, rgb_only.predict(color, view="side").masks)
    # the edge model saw the zoom crop's depth channel, letterboxed like its colour
    window = both.zoom_window(both._run(color, conf=min(cfg.zoom_conf, cfg.conf)).result)
    crop_rgb, _ = crop_square(color, *window)
    crop = with_depth(crop_rgb, crop_square(depth, *window, color=0)[0])
    boxed, _, _ = letterbox(crop, (128, 128), color=(114, 114, 114, 0))
    x = model.seen[-1][0].numpy()
    assert x.shape[0] == 4
    np.testing.assert_allclose(x[3], boxed[..., 3] / 255.0, atol=1e-6)
    assert (boxed[..., 3] == 148).any()  # the band's level reached the model
    with pytest.raises(ValidationError, match="not as a zooming main model"):
        Predictor(SurfaceOnlyModel(), cfg, in_channels=4)


def test_a_depth_runs_weights_file_builds_a_four_channel_predictor(tmp_path):
    from sunkit.seg.model import build_model
    from sunkit.seg.predict import load_predictor
    from sunkit.seg.weights import checkpoint_to_weights, export_weights, load_weights, read_weights_meta

    state = build_model("mbla-yolo", num_classes=1, in_channels=4).state_dict()
    ck = {"ema": state, "config": {"variant": "mbla-yolo", "imgsz": 64, "classes": [1], "depth_channel": True},
          "epoch": 1, "wall_time_s": 1.0}
    assert checkpoint_to_weights(ck)["in_channels"] == 4
    rgb = dict(ck, config={**ck["config"], "depth_channel": False}, ema=build_model("mbla-yolo", num_classes=1).state_dict())
    assert "in_channels" not in checkpoint_to_weights(rgb)  # 3-channel files stay as they were
    torch.save(ck, tmp_path / "last.pt")
    path = export_weights(tmp_path / "last.pt", tmp_path / "edge.pt")
    assert read_weights_meta(path)["in_channels"] == 4
    assert load_weights(path)[0].in_channels == 4
    assert load_predictor(path).in_channels == 4


def test_a_four_channel_model_runs_the_same_through_onnx_runtime_and_torch(tmp_path, monkeypatch):
    from sunkit.seg.model import build_model
    from sunkit.seg.predict import load_predictor
    from sunkit.seg.predict_config import PredictConfig
    from sunkit.seg.weights import export_weights

    monkeypatch.setenv("SUNKIT_ONNX_CACHE", str(tmp_path / "cache"))
    torch.manual_seed(0)
    ck = {"ema": build_model("mbla-yolo", num_classes=1, in_channels=4).state_dict(),
          "config": {"variant": "mbla-yolo", "imgsz": 64, "classes": [1], "depth_channel": True},
          "epoch": 1, "wall_time_s": 1.0}
    torch.save(ck, tmp_path / "last.pt")
    path = export_weights(tmp_path / "last.pt", tmp_path / "edge.pt")
    rgb = np.random.default_rng(0).integers(0, 255, (48, 64, 3), dtype=np.uint8)
    depth = np.random.default_rng(1).uniform(400, 600, (48, 64))
    fast = load_predictor(path, PredictConfig(backend="onnx", zoom=False))
    ref = load_predictor(path, PredictConfig(backend="torch", zoom=False))
    assert fast.in_channels == ref.in_channels == 4
    x = np.concatenate([rgb, encode_depth(depth)[..., None]], 2).transpose(2, 0, 1)[None].astype(np.float32) / 255
    x = np.pad(x, ((0, 0), (0, 0), (8, 8), (0, 0)))  # a 64 x 64 letterbox of the 48 x 64 image
    a, b = fast._forward(x), ref._forward(x)
    np.testing.assert_allclose(a[0], b[0], rtol=1e-3, atol=1e-3)
    assert fast.predict(rgb, depth_mm=depth).masks.shape == (2, 48, 64)
    # a cached export loads without the weights' torch model and still knows it reads depth
    assert load_predictor(path, PredictConfig(backend="onnx", zoom=False)).in_channels == 4
