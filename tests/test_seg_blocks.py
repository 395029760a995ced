"""Per-block tests of sunkit.seg.blocks and sunkit.seg.ckmb: shapes, gradients, finiteness, fusion."""

import pytest

torch = pytest.importorskip("torch")

from torch import nn  # noqa: E402

from sunkit.seg.blocks import (  # noqa: E402
    C2PSA,
    DFL,
    SPPF,
    Attention,
    Bottleneck,
    C3k,
    C3k2,
    Conv,
    DWConv,
    Proto,
    PSABlock,
)
from sunkit.seg.ckmb import CKMB, ChannelAttention, EffectiveSE, MBConv, SqueezeExcite  # noqa: E402


def _nparams(m: nn.Module) -> int:
    return sum(p.numel() for p in m.parameters())


def _check_forward_backward(block: nn.Module, x: torch.Tensor, out_shape: tuple[int, ...]) -> None:
    x = x.clone().requires_grad_(True)
    y = block(x)
    assert tuple(y.shape) == out_shape
    assert torch.isfinite(y).all()
    y.square().mean().backward()
    assert x.grad is not None and torch.isfinite(x.grad).all() and x.grad.abs().sum() > 0
    for name, p in block.named_parameters():
        if p.requires_grad:
            assert p.grad is not None, name
            assert torch.isfinite(p.grad).all(), name


BLOCK_CASES = {
    "conv_s2": (lambda: Conv(3, 16, 3, 2), (2, 3, 16, 16), (2, 16, 8, 8)),
    "dwconv": (lambda: DWConv(16, 32, 3), (2, 16, 8, 8), (2, 32, 8, 8)),
    "bottleneck": (lambda: Bottleneck(16, 16), (2, 16, 8, 8), (2, 16, 8, 8)),
    "c3k": (lambda: C3k(32, 32, 2), (2, 32, 8, 8), (2, 32, 8, 8)),
    "c3k2": (lambda: C3k2(32, 64, 1, c3k=False, e=0.25), (2, 32, 8, 8), (2, 64, 8, 8)),
    "c3k2_c3k": (lambda: C3k2(64, 64, 1, c3k=True), (2, 64, 4, 4), (2, 64, 4, 4)),
    "sppf": (lambda: SPPF(64, 64), (2, 64, 4, 4), (2, 64, 4, 4)),
    "attention": (lambda: Attention(128, num_heads=2, attn_ratio=0.5), (2, 128, 4, 4), (2, 128, 4, 4)),
    "psablock": (lambda: PSABlock(128, num_heads=2), (2, 128, 4, 4), (2, 128, 4, 4)),
    "c2psa": (lambda: C2PSA(256, 256, 1), (1, 256, 2, 2), (1, 256, 2, 2)),
    "proto": (lambda: Proto(64, 64, 32), (2, 64, 8, 8), (2, 32, 16, 16)),
    "mbconv_ese": (lambda: MBConv(16, 16, attn="ese"), (2, 16, 8, 8), (2, 16, 8, 8)),
    "mbconv_ca": (lambda: MBConv(16, 16, attn="ca"), (2, 16, 8, 8), (2, 16, 8, 8)),
    "mbconv_se": (lambda: MBConv(16, 16, attn="se", e=6), (2, 16, 8, 8), (2, 16, 8, 8)),
    "mbconv_none": (lambda: MBConv(16, 24, attn="none"), (2, 16, 8, 8), (2, 24, 8, 8)),
    "ckmb": (lambda: CKMB(32, 64, 1, e=0.25), (2, 32, 8, 8), (2, 64, 8, 8)),
    "ckmb_c3k": (lambda: CKMB(64, 64, 1, c3k=True), (2, 64, 4, 4), (2, 64, 4, 4)),
}


@pytest.mark.parametrize("case", sorted(BLOCK_CASES))
def test_block_forward_backward_shapes_and_finite(case):
    torch.manual_seed(0)
    factory, in_shape, out_shape = BLOCK_CASES[case]
    block = factory().train()
    _check_forward_backward(block, torch.rand(in_shape), out_shape)


def test_conv_batchnorm_uses_reference_eps_and_momentum():
    bn = Conv(3, 8, 3).bn
    assert bn.eps == pytest.approx(1e-3)
    assert bn.momentum == pytest.approx(0.03)


def test_conv_fuse_keeps_outputs_with_nontrivial_bn_stats():
    torch.manual_seed(0)
    conv = Conv(8, 16, 3, 2, act=True)
    with torch.no_grad():
        conv.bn.running_mean.uniform_(-1, 1)
        conv.bn.running_var.uniform_(0.2, 3)
        conv.bn.weight.uniform_(0.5, 1.5)
        conv.bn.bias.uniform_(-0.5, 0.5)
    conv.eval()
    x = torch.randn(2, 8, 9, 9)
    ref = conv(x)
    conv.fuse()
    assert conv.bn is None and conv.conv.bias is not None
    assert (conv(x) - ref).abs().max().item() <= 1e-5


def test_bottleneck_residual_only_when_channels_match():
    assert Bottleneck(16, 16).add
    assert not Bottleneck(16, 32).add
    assert not Bottleneck(16, 16, shortcut=False).add


def test_c3k2_param_count_matches_spec_layer2():
    # YOLO11n-seg layer 2: C3k2 32->64, n=1, c3k=False, e=0.25 -> 6,640 params
    assert _nparams(C3k2(32, 64, 1, c3k=False, e=0.25)) == 6640


def test_c3k2_c3k_param_count_matches_spec_layer6():
    assert _nparams(C3k2(128, 128, 1, c3k=True, e=0.5)) == 87040


def test_sppf_param_count_matches_spec_layer9():
    assert _nparams(SPPF(256, 256, 5)) == 164608


def test_c2psa_param_count_matches_spec_layer10():
    assert _nparams(C2PSA(256, 256, 1, e=0.5)) == 249728


def test_proto_param_count_matches_spec():
    assert _nparams(Proto(64, 64, 32)) == 92544


def test_attention_matches_explicit_softmax_formula():
    torch.manual_seed(0)
    att = Attention(128, num_heads=2, attn_ratio=0.5).eval()
    x = torch.randn(1, 128, 3, 5)
    b, c, h, w = x.shape
    qkv = att.qkv(x).view(b, 2, 2 * 32 + 64, h * w)
    q, k, v = qkv.split([32, 32, 64], dim=2)
    attn = ((q.transpose(-2, -1) @ k) * 32**-0.5).softmax(dim=-1)
    ref = (v @ attn.transpose(-2, -1)).view(b, c, h, w) + att.pe(v.reshape(b, c, h, w))
    ref = att.proj(ref)
    assert (att(x) - ref).abs().max().item() <= 1e-5


def test_dfl_returns_expectation_of_bins():
    dfl = DFL(16)
    logits = torch.full((1, 64, 2), -1e4)
    # anchor 0: all four sides put all mass on bin 3; anchor 1: uniform -> expectation 7.5
    logits[0, [3, 19, 35, 51], 0] = 0.0
    logits[0, :, 1] = 0.0
    out = dfl(logits)
    assert out.shape == (1, 4, 2)
    assert torch.allclose(out[0, :, 0], torch.full((4,), 3.0))
    assert torch.allclose(out[0, :, 1], torch.full((4,), 7.5))


def test_dfl_weights_are_frozen():
    assert not any(p.requires_grad for p in DFL(16).parameters())


def test_mbconv_ese_param_count_matches_spec_layer2_fused():
    # CKMB at layer 2 has 11,120 fused params
    m = CKMB(32, 64, 1, e=0.25, attn="ese").eval()
    for mod in m.modules():
        if isinstance(mod, Conv):
            mod.fuse()
    assert _nparams(m) == 11120


def test_attention_modules_keep_shape_and_gate_range():
    x = torch.rand(2, 32, 5, 5)
    for att in (EffectiveSE(32), ChannelAttention(32), SqueezeExcite(32, 4)):
        y = att(x)
        assert y.shape == x.shape
        # every gate is in [0, 1], so |y| <= |x|
        assert (y.abs() <= x.abs() + 1e-6).all()


def test_mbconv_rejects_unknown_attention():
    with pytest.raises(ValueError, match="attn"):
        MBConv(16, 16, attn="cbam")
