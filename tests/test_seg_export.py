"""Tests of sunkit.seg.export: ONNX export (opset >= 17) and onnxruntime parity."""

import pytest

torch = pytest.importorskip("torch")
onnx = pytest.importorskip("onnx")
pytest.importorskip("onnxruntime")

from sunkit.errors import DataFileError, ValidationError  # noqa: E402
from sunkit.seg.export import check_onnx_parity, export_onnx  # noqa: E402
from sunkit.seg.model import build_model  # noqa: E402


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    torch.manual_seed(0)
    model = build_model("mbla-yolo", num_classes=2)
    with torch.no_grad():  # non-trivial BN statistics so that folding is exercised
        for mod in model.modules():
            if isinstance(mod, torch.nn.BatchNorm2d):
                mod.running_mean.uniform_(-0.2, 0.2)
                mod.running_var.uniform_(0.5, 2.0)
    path = export_onnx(model, tmp_path_factory.mktemp("onnx") / "mbla.onnx", imgsz=64)
    return model, path


def test_export_onnx_opset_at_least_17(exported):
    _, path = exported
    proto = onnx.load(str(path))
    assert max(o.version for o in proto.opset_import if o.domain in ("", "ai.onnx")) >= 17


def test_export_onnx_io_names_and_shapes(exported):
    _, path = exported
    graph = onnx.load(str(path)).graph
    assert [i.name for i in graph.input] == ["images"]
    assert [o.name for o in graph.output] == ["preds", "proto"]
    dims = [[d.dim_value for d in o.type.tensor_type.shape.dim] for o in graph.output]
    assert dims == [[1, 4 + 2 + 32, 84], [1, 32, 16, 16]]


def test_check_onnx_parity_within_1e4(exported):
    model, path = exported
    parity = check_onnx_parity(model, path, seed=3)
    assert parity.passed
    # at 64 px even the pixel boxes agree to 1e-4 absolute
    diffs = (parity.max_abs_diff_boxes_px, parity.max_abs_diff_scores, parity.max_abs_diff_coeffs)
    assert max(diffs) <= 1e-4 and parity.max_abs_diff_proto <= 1e-4


def test_export_onnx_does_not_modify_model(exported):
    model, _ = exported
    assert any(isinstance(m, torch.nn.BatchNorm2d) for m in model.modules())
    assert model.training


def test_export_onnx_rejects_low_opset(tmp_path):
    with pytest.raises(ValidationError, match="opset"):
        export_onnx(build_model("yolo11n-seg"), tmp_path / "m.onnx", imgsz=64, opset=13)


def test_check_onnx_parity_missing_file_raises(tmp_path):
    with pytest.raises(DataFileError, match="not found"):
        check_onnx_parity(build_model("yolo11n-seg"), tmp_path / "missing.onnx")


def test_check_onnx_parity_detects_other_weights(exported):
    _, path = exported
    torch.manual_seed(123)
    other = build_model("mbla-yolo", num_classes=2)
    assert not check_onnx_parity(other, path).passed
