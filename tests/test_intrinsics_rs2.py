"""Intrinsics as RealSense writes them (rs2_intrinsics fields), a separate depth scale, and distortion
that sunkit cannot apply being refused instead of ignored."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from sunkit.cli import app
from sunkit.errors import IntrinsicsError
from sunkit.io import Capture, Intrinsics, read_capture, read_intrinsics, write_capture

RS2 = {"width": 640, "height": 480, "ppx": 321.5, "ppy": 239.25, "fx": 615.0, "fy": 615.5,
       "model": "distortion.inverse_brown_conrady", "coeffs": [0.0, 0.0, 0.0, 0.0, 0.0]}


def _write(path, obj):
    path.write_text(json.dumps(obj))
    return path


def test_read_intrinsics_rs2_fields_with_depth_scale_key(tmp_path):
    intr = read_intrinsics(_write(tmp_path / "rs.json", {**RS2, "depth_scale": 0.001}))
    assert (intr.width, intr.height, intr.cx, intr.cy, intr.fx, intr.fy) == (640, 480, 321.5, 239.25, 615.0, 615.5)
    assert intr.distortion == {"model": "inverse_brown_conrady", "coeffs": [0.0] * 5}
    assert intr.mm_per_unit == pytest.approx(1.0)


def test_read_intrinsics_rs2_depth_scale_given_separately(tmp_path):
    intr = read_intrinsics(_write(tmp_path / "rs.json", RS2), depth_scale=0.0001)  # a D405: 0.1 mm per unit
    assert intr.depth_scale == 0.0001
    assert intr.mm_per_unit == pytest.approx(0.1)


def test_read_intrinsics_without_depth_scale_says_how_to_give_it(tmp_path):
    with pytest.raises(IntrinsicsError, match=r"rs\.json: missing key\(s\) 'depth_scale'.*--depth-scale"):
        read_intrinsics(_write(tmp_path / "rs.json", RS2))


def test_read_intrinsics_conflicting_depth_scales_raise(tmp_path):
    with pytest.raises(IntrinsicsError, match=r"rs\.json: the file says depth_scale 0\.001 but 0\.0001 was given"):
        read_intrinsics(_write(tmp_path / "rs.json", {**RS2, "depth_scale": 0.001}), depth_scale=0.0001)


@pytest.mark.parametrize("model", ["Inverse Brown Conrady", 2, "distortion.inverse_brown_conrady",
                                   "inverse-brown-conrady"])
def test_read_intrinsics_accepts_realsense_model_spellings(tmp_path, model):
    intr = read_intrinsics(_write(tmp_path / "rs.json", {**RS2, "model": model, "depth_scale": 0.001}))
    assert intr.distortion["model"] == "inverse_brown_conrady"


@pytest.mark.parametrize("model", ["brown_conrady", "inverse_brown_conrady", "modified_brown_conrady", "plumb_bob"])
def test_read_intrinsics_refuses_nonzero_coefficients_naming_the_file(tmp_path, model):
    obj = {**RS2, "model": model, "coeffs": [0.12, -0.3, 0.0, 0.001, 0.0], "depth_scale": 0.001}
    with pytest.raises(IntrinsicsError, match=rf"d455\.json: distortion {model} with non-zero coefficients"):
        read_intrinsics(_write(tmp_path / "d455.json", obj))


def test_read_intrinsics_refuses_nonzero_coefficients_in_contract_form(tmp_path):
    obj = {"width": 64, "height": 48, "fx": 50.0, "fy": 50.0, "cx": 32.0, "cy": 24.0, "depth_scale": 0.001,
           "distortion": {"model": "brown_conrady", "coeffs": [0.05, 0, 0, 0, 0]}}
    with pytest.raises(IntrinsicsError, match=r"i\.json: .*does not undistort"):
        read_intrinsics(_write(tmp_path / "i.json", obj))


@pytest.mark.parametrize("model", ["kannala_brandt4", "ftheta", 5])
def test_read_intrinsics_refuses_fisheye_models_even_with_zero_coefficients(tmp_path, model):
    with pytest.raises(IntrinsicsError, match=r"t265\.json: distortion model '(kannala_brandt4|ftheta)' is a fisheye"):
        read_intrinsics(_write(tmp_path / "t265.json", {**RS2, "model": model, "depth_scale": 0.001}))


def test_read_intrinsics_model_none_ignores_its_coefficients(tmp_path):
    # rs2 "none" means no distortion whatever the coefficient slots hold
    intr = read_intrinsics(_write(tmp_path / "rs.json", {**RS2, "model": "None", "coeffs": [1, 2, 3, 4, 5],
                                                         "depth_scale": 0.001}))
    assert intr.distortion["model"] == "none"


def test_read_intrinsics_unknown_model_raises(tmp_path):
    with pytest.raises(IntrinsicsError, match=r"rs\.json: unknown distortion model 'pinhole-ish'"):
        read_intrinsics(_write(tmp_path / "rs.json", {**RS2, "model": "pinhole-ish", "depth_scale": 0.001}))


def test_read_intrinsics_model_without_coeffs_raises(tmp_path):
    obj = {k: v for k, v in RS2.items() if k != "coeffs"} | {"depth_scale": 0.001}
    with pytest.raises(IntrinsicsError, match=r"rs\.json: RealSense intrinsics need both 'model' and 'coeffs'"):
        read_intrinsics(_write(tmp_path / "rs.json", obj))


def test_read_intrinsics_conflicting_cx_and_ppx_raise(tmp_path):
    with pytest.raises(IntrinsicsError, match=r"both 'cx' \(300\.0\) and 'ppx' \(321\.5\)"):
        read_intrinsics(_write(tmp_path / "rs.json", {**RS2, "cx": 300.0, "depth_scale": 0.001}))


def test_intrinsics_constructor_refuses_nonzero_distortion():
    with pytest.raises(IntrinsicsError, match="non-zero coefficients"):
        Intrinsics(64, 48, 50.0, 50.0, 32.0, 24.0, 0.001, {"model": "brown_conrady", "coeffs": [0.1, 0, 0, 0, 0]})


def test_read_capture_refuses_distorted_intrinsics_naming_the_json(tmp_path):
    cap = Capture(np.zeros((48, 64, 3), np.uint8), np.full((48, 64), 500, np.uint16),
                  Intrinsics(64, 48, 50.0, 50.0, 31.5, 23.5))
    write_capture(cap, tmp_path / "c.png", tmp_path / "d.png", tmp_path / "i.json")
    raw = json.loads((tmp_path / "i.json").read_text())
    _write(tmp_path / "i.json", raw | {"model": "brown_conrady", "coeffs": [0.0, 0.02, 0.0, 0.0, 0.0]})
    with pytest.raises(IntrinsicsError, match=r"i\.json: distortion brown_conrady with non-zero"):
        read_capture(tmp_path / "c.png", tmp_path / "d.png", tmp_path / "i.json")


def test_cli_import_intrinsics_writes_the_contract_form(tmp_path):
    src = _write(tmp_path / "rs.json", RS2)
    res = CliRunner().invoke(app, ["import", "intrinsics", str(src), "--out", str(tmp_path / "o" / "i.json"),
                                   "--depth-scale", "0.001"])
    assert res.exit_code == 0, res.output
    written = json.loads((tmp_path / "o" / "i.json").read_text())
    assert {"cx", "cy", "depth_scale"} <= set(written) and "ppx" not in written and "model" not in written
    assert written["distortion"] == {"model": "inverse_brown_conrady", "coeffs": [0.0] * 5}
    assert read_intrinsics(tmp_path / "o" / "i.json").cx == 321.5


def test_cli_import_intrinsics_with_distortion_is_one_line(tmp_path):
    src = _write(tmp_path / "d455.json", {**RS2, "coeffs": [0.1, 0, 0, 0, 0]})
    res = CliRunner().invoke(app, ["import", "intrinsics", str(src), "--out", str(tmp_path / "i.json"),
                                   "--depth-scale", "0.001"])
    assert res.exit_code == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("sunkit: error: ") and "d455.json" in lines[0]
    assert not (tmp_path / "i.json").exists()
