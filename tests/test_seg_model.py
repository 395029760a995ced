"""Tests of sunkit.seg.model and sunkit.seg.head: pinned sizes, output interface, decoding, fusion."""

import math

import pytest

torch = pytest.importorskip("torch")

from sunkit.errors import ModelError  # noqa: E402
from sunkit.seg.head import bbox2dist, dist2bbox, make_anchors  # noqa: E402
from sunkit.seg.model import VARIANTS, build_model, list_variants  # noqa: E402

# (variant, nc) -> (params, params_fused). yolo11n-seg: the reference implementation's exact counts; the others:
# the MBLA-YOLO port's figures (fused nc=1: CKMB 3,127,715, LADH 2,403,307 / 2,412,563 unfused, MBLA 2,696,259;
# nc=2 adds 195), all reproduced exactly.
PINNED = {
    ("yolo11n-seg", 1): (2_842_803, 2_834_763),
    ("yolo11n-seg", 2): (2_842_998, 2_834_958),
    ("yolo11n-seg-ckmb", 1): (3_139_555, 3_127_715),
    ("yolo11n-seg-ckmb", 2): (3_139_750, 3_127_910),
    ("yolo11n-seg-ladh", 1): (2_412_563, 2_403_307),
    ("yolo11n-seg-ladh", 2): (2_412_758, 2_403_502),
    ("mbla-yolo", 1): (2_709_315, 2_696_259),
    ("mbla-yolo", 2): (2_709_510, 2_696_454),
}


def _nparams(m) -> int:
    return sum(p.numel() for p in m.parameters())


def _randomize_bn(model, seed: int = 0) -> None:
    g = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for mod in model.modules():
            if isinstance(mod, torch.nn.BatchNorm2d):
                n = mod.num_features
                mod.running_mean.copy_(torch.rand(n, generator=g) * 0.4 - 0.2)
                mod.running_var.copy_(torch.rand(n, generator=g) * 1.5 + 0.5)
                mod.weight.copy_(torch.rand(n, generator=g) * 0.5 + 0.75)
                mod.bias.copy_(torch.rand(n, generator=g) * 0.2 - 0.1)


def test_list_variants_names_the_four_variants():
    assert list_variants() == ["yolo11n-seg", "yolo11n-seg-ckmb", "yolo11n-seg-ladh", "mbla-yolo"]


@pytest.mark.parametrize(("variant", "nc"), sorted(PINNED))
def test_build_model_param_counts_pinned(variant, nc):
    model = build_model(variant, num_classes=nc)
    params, fused = PINNED[(variant, nc)]
    assert _nparams(model) == params
    model.eval().fuse()
    assert _nparams(model) == fused


def test_build_model_default_is_mbla_with_two_classes():
    model = build_model()
    assert model.variant == "mbla-yolo"
    assert model.num_classes == 2 and model.reg_max == 16 and model.num_masks == 32


def test_build_model_stride_tensor():
    assert torch.equal(build_model("yolo11n-seg").stride, torch.tensor([8.0, 16.0, 32.0]))


def test_build_model_unknown_variant_raises():
    with pytest.raises(ModelError, match="unknown variant"):
        build_model("yolo12n-seg")


def test_build_model_unknown_scale_raises():
    with pytest.raises(ModelError, match="scale"):
        build_model("yolo11n-seg", scale="q")


def test_build_model_zero_classes_raises():
    with pytest.raises(ModelError, match="num_classes"):
        build_model("yolo11n-seg", num_classes=0)


def test_dfl_is_the_only_frozen_parameter():
    model = build_model("yolo11n-seg", num_classes=1)
    frozen = [n for n, p in model.named_parameters() if not p.requires_grad]
    assert frozen == ["head.dfl.conv.weight"]


def test_head_bias_init_matches_reference():
    head = build_model("yolo11n-seg", num_classes=1).head
    expected = [math.log(5 / 1 / (640 / s) ** 2) for s in (8, 16, 32)]
    for level, cls_conv in enumerate(head.cv3):
        assert torch.allclose(cls_conv[-1].bias, torch.full((1,), expected[level]))
        assert torch.all(head.cv2[level][-1].bias == 1.0)
    assert expected[0] == pytest.approx(-7.1546, abs=1e-4)


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_train_forward_shapes_and_gradients(variant):
    torch.manual_seed(0)
    model = build_model(variant, num_classes=2).train()
    x = torch.rand(2, 3, 64, 96)
    feats, mc, proto = model(x)
    assert [tuple(f.shape) for f in feats] == [(2, 66, 8, 12), (2, 66, 4, 6), (2, 66, 2, 3)]
    assert tuple(mc.shape) == (2, 32, 96 + 24 + 6)
    assert tuple(proto.shape) == (2, 32, 16, 24)
    loss = sum(f.square().mean() for f in feats) + mc.square().mean() + proto.mean()
    loss.backward()
    grads = [p.grad for p in model.parameters() if p.requires_grad]
    assert all(g is not None and torch.isfinite(g).all() for g in grads)


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_eval_forward_shapes_and_ranges(variant):
    torch.manual_seed(0)
    model = build_model(variant, num_classes=1).eval()
    with torch.inference_mode():
        preds, proto = model(torch.rand(1, 3, 64, 64))
    assert tuple(preds.shape) == (1, 4 + 1 + 32, 64 + 16 + 4)
    assert tuple(proto.shape) == (1, 32, 16, 16)
    assert torch.isfinite(preds).all() and torch.isfinite(proto).all()
    scores = preds[:, 4:5]
    assert (scores >= 0).all() and (scores <= 1).all()
    assert (preds[:, 2:4] > 0).all()  # widths and heights


def test_eval_forward_raw_true_returns_training_outputs():
    model = build_model("yolo11n-seg").eval()
    with torch.inference_mode():
        feats, mc, proto = model(torch.rand(1, 3, 64, 64), raw=True)
    assert len(feats) == 3 and tuple(mc.shape) == (1, 32, 84) and tuple(proto.shape) == (1, 32, 16, 16)


def test_eval_preds_are_decoded_from_train_outputs():
    torch.manual_seed(1)
    model = build_model("yolo11n-seg-ladh", num_classes=2).eval()
    x = torch.rand(1, 3, 64, 64)
    with torch.inference_mode():
        feats, mc, _ = model(x, raw=True)
        preds, _ = model(x)
    assert torch.allclose(preds[:, 4 + 2 :], mc)
    cls_logits = torch.cat([f[:, 64:].flatten(2) for f in feats], 2)
    assert torch.allclose(preds[:, 4:6], cls_logits.sigmoid())


def test_decode_known_distances_gives_expected_boxes():
    head = build_model("yolo11n-seg", num_classes=1).eval().head
    feats = []
    for h in (4, 2, 1):
        f = torch.full((1, 65, h, h), -1e4)
        # sides l, t, r, b = 1, 2, 3, 4 bins
        for side, d in enumerate((1, 2, 3, 4)):
            f[0, side * 16 + d] = 0.0
        f[0, 64] = 0.0  # class logit 0 -> score 0.5
        feats.append(f)
    out = head.decode(feats)  # [1, 5, 21]
    # level 0 (stride 8), cell row 1, col 2 -> anchor (2.5, 1.5): x1 = 1.5, y1 = -0.5, x2 = 5.5, y2 = 5.5
    a = 1 * 4 + 2
    cx, cy, w, h = out[0, :4, a].tolist()
    assert (cx, cy, w, h) == pytest.approx((3.5 * 8, 2.5 * 8, 4 * 8, 6 * 8), abs=1e-4)
    # level 2 (stride 32), only cell -> anchor (0.5, 0.5)
    cx, cy, w, h = out[0, :4, -1].tolist()
    assert (cx, cy, w, h) == pytest.approx((1.5 * 32, 1.5 * 32, 4 * 32, 6 * 32), abs=1e-4)
    assert torch.allclose(out[0, 4], torch.full((21,), 0.5))


def test_make_anchors_centres_and_strides():
    feats = [torch.zeros(1, 1, 2, 3), torch.zeros(1, 1, 1, 2)]
    pts, st = make_anchors(feats, [8.0, 16.0])
    assert pts.shape == (8, 2) and st.shape == (8, 1)
    assert pts[:6].tolist() == [[0.5, 0.5], [1.5, 0.5], [2.5, 0.5], [0.5, 1.5], [1.5, 1.5], [2.5, 1.5]]
    assert pts[6:].tolist() == [[0.5, 0.5], [1.5, 0.5]]
    assert st.squeeze(1).tolist() == [8.0] * 6 + [16.0] * 2


def test_dist2bbox_xyxy_and_xywh():
    anchors = torch.tensor([[5.0, 5.0]])
    dist = torch.tensor([[1.0, 2.0, 3.0, 4.0]])
    assert dist2bbox(dist, anchors, xywh=False).tolist() == [[4.0, 3.0, 8.0, 9.0]]
    assert dist2bbox(dist, anchors, xywh=True).tolist() == [[6.0, 6.0, 4.0, 6.0]]


def test_bbox2dist_inverts_dist2bbox_and_clamps():
    anchors = torch.tensor([[5.0, 5.0], [5.0, 5.0]])
    dist = torch.tensor([[1.0, 2.0, 3.0, 4.0], [0.5, 20.0, 0.0, 1.0]])
    back = bbox2dist(anchors, dist2bbox(dist, anchors, xywh=False), 16)
    assert torch.allclose(back[0], dist[0])
    assert back[1, 1].item() == pytest.approx(14.99)


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_fuse_keeps_eval_outputs(variant):
    torch.manual_seed(0)
    model = build_model(variant, num_classes=2)
    _randomize_bn(model)
    model.eval()
    x = torch.rand(1, 3, 64, 64)
    with torch.inference_mode():
        ref_preds, ref_proto = model(x)
        model.fuse()
        preds, proto = model(x)
    assert not any(isinstance(m, torch.nn.BatchNorm2d) for m in model.modules())
    assert (preds - ref_preds).abs().max().item() <= 1e-4
    assert (proto - ref_proto).abs().max().item() <= 1e-4


def test_scale_s_builds_wider_model():
    model = build_model("mbla-yolo", scale="s").eval()
    assert model.layers[0].conv.out_channels == 32
    with torch.inference_mode():
        preds, proto = model(torch.rand(1, 3, 64, 64))
    assert tuple(preds.shape) == (1, 38, 84) and tuple(proto.shape) == (1, 32, 16, 16)


def test_scale_m_forces_c3k_and_caps_channels():
    model = build_model("yolo11n-seg", scale="m")
    assert model.layers[7].conv.out_channels == 512  # 1024 capped at 512
    assert all(type(blk).__name__ == "C3k" for blk in model.layers[2].m)
