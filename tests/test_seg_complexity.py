"""Tests of sunkit.seg.complexity: both GFLOP conventions against the reference implementation's published counts."""

import pytest

torch = pytest.importorskip("torch")

from sunkit.errors import ValidationError  # noqa: E402
from sunkit.seg.complexity import (  # noqa: E402
    count_macs,
    format_model_info,
    gflops,
    model_info,
    model_info_true,
)
from sunkit.seg.model import build_model  # noqa: E402


def test_model_info_keys_exact():
    info = model_info("yolo11n-seg")
    assert list(info) == ["variant", "params", "params_fused", "gflops", "gflops_fused"]


def test_model_info_baseline_matches_reference_convention():
    info = model_info("yolo11n-seg", num_classes=1)
    assert info["params"] == 2_842_803 and info["params_fused"] == 2_834_763
    assert info["gflops"] == pytest.approx(10.356, abs=1e-3)
    assert info["gflops_fused"] == pytest.approx(10.201, abs=1e-3)


def test_model_info_ladh_matches_spec():
    info = model_info("yolo11n-seg-ladh", num_classes=1)
    assert info["gflops_fused"] == pytest.approx(8.594, abs=1e-3)


def test_model_info_ckmb_reference_convention_matches_spec_proxy_number():
    assert model_info("yolo11n-seg-ckmb", num_classes=1)["gflops_fused"] == pytest.approx(10.398, abs=1e-3)


def test_model_info_true_ckmb_and_mbla_match_true_640_numbers():
    assert model_info_true("yolo11n-seg-ckmb", num_classes=1)["gflops_fused"] == pytest.approx(
        10.028, abs=1e-3
    )
    assert model_info_true("mbla-yolo", num_classes=1)["gflops_fused"] == pytest.approx(8.421, abs=1e-3)


def test_gflops_conventions_agree_for_baseline_at_320():
    model = build_model("yolo11n-seg").eval()
    assert gflops(model, imgsz=320, convention="true") == pytest.approx(
        gflops(model, imgsz=320, convention="reference"), rel=1e-6
    )


def test_gflops_reference_scales_quadratically_with_imgsz():
    model = build_model("yolo11n-seg").eval()
    assert gflops(model, imgsz=320) == pytest.approx(gflops(model, imgsz=640) / 4, rel=1e-9)


def test_count_macs_single_conv_by_hand():
    conv = torch.nn.Sequential(torch.nn.Conv2d(3, 8, 3, padding=1, bias=False))
    # out numel 8*4*4 = 128 times C_in*k*k = 27
    assert count_macs(conv, 4, 4) == 128 * 27


def test_count_macs_restores_training_mode():
    model = build_model("yolo11n-seg").train()
    count_macs(model, 32, 32)
    assert model.training


def test_gflops_rejects_unknown_convention():
    with pytest.raises(ValidationError, match="convention"):
        gflops(build_model("yolo11n-seg"), convention="thop")


def test_gflops_true_rejects_size_not_multiple_of_32():
    with pytest.raises(ValidationError, match="multiple of 32"):
        gflops(build_model("yolo11n-seg"), imgsz=100, convention="true")


def test_format_model_info_mentions_both_conventions():
    info = {"variant": "v", "params": 1234567, "params_fused": 1234000, "gflops": 10.35, "gflops_fused": 10.2}
    other = dict(info, gflops=10.1, gflops_fused=10.0)
    text = format_model_info(info, other)
    assert "1,234,567" in text and "10.200" in text and "10.000" in text
    assert "reference" in text and "full-resolution" in text
