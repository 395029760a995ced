import json

import cv2
import numpy as np
import pytest

from sunkit.errors import CaptureError, DataFileError, IntrinsicsError
from sunkit.io import Capture, Intrinsics, read_capture, read_intrinsics, write_capture, write_intrinsics


def _intr(w=32, h=24):
    return Intrinsics(width=w, height=h, fx=30.0, fy=30.0, cx=w / 2, cy=h / 2, depth_scale=0.001)


def _capture(w=32, h=24):
    rng = np.random.default_rng(0)
    color = rng.integers(0, 255, (h, w, 3), dtype=np.uint8)
    depth = rng.integers(0, 2000, (h, w), dtype=np.uint16)
    return Capture(color, depth, _intr(w, h))


def _write_json(path, d):
    path.write_text(json.dumps(d))
    return path


def test_capture_roundtrip_preserves_pixels(tmp_path):
    cap = _capture()
    write_capture(cap, tmp_path / "c.png", tmp_path / "d.png", tmp_path / "i.json")
    back = read_capture(tmp_path / "c.png", tmp_path / "d.png", tmp_path / "i.json")
    assert np.array_equal(back.color, cap.color)
    assert np.array_equal(back.depth, cap.depth)
    assert back.intrinsics == cap.intrinsics


def test_write_capture_is_deterministic(tmp_path):
    cap = _capture()
    write_capture(cap, tmp_path / "c1.png", tmp_path / "d1.png", tmp_path / "i1.json")
    write_capture(cap, tmp_path / "c2.png", tmp_path / "d2.png", tmp_path / "i2.json")
    assert (tmp_path / "c1.png").read_bytes() == (tmp_path / "c2.png").read_bytes()
    assert (tmp_path / "d1.png").read_bytes() == (tmp_path / "d2.png").read_bytes()


def test_depth_mm_uses_depth_scale():
    cap = Capture(np.zeros((2, 2, 3), np.uint8), np.full((2, 2), 500, np.uint16),
                  Intrinsics(2, 2, 1.0, 1.0, 1.0, 1.0, depth_scale=0.0001))
    assert np.allclose(cap.depth_mm(), 50.0)


def test_read_intrinsics_accepts_realsense_ppx_ppy(tmp_path):
    p = _write_json(tmp_path / "i.json", {"width": 640, "height": 480, "fx": 615.0, "fy": 615.5,
                                          "ppx": 320.1, "ppy": 240.2, "depth_scale": 0.001})
    intr = read_intrinsics(p)
    assert (intr.cx, intr.cy) == (320.1, 240.2)
    assert intr.K[0, 2] == 320.1


def test_read_intrinsics_missing_key_names_file_and_key(tmp_path):
    p = _write_json(tmp_path / "i.json", {"width": 640, "height": 480, "fx": 615.0, "fy": 615.0, "cx": 1, "cy": 1})
    with pytest.raises(IntrinsicsError, match=r"i\.json: missing key\(s\) 'depth_scale'"):
        read_intrinsics(p)


def test_read_intrinsics_nonpositive_focal_length(tmp_path):
    p = _write_json(tmp_path / "i.json", {"width": 640, "height": 480, "fx": 0, "fy": 615.0, "cx": 1, "cy": 1,
                                          "depth_scale": 0.001})
    with pytest.raises(IntrinsicsError, match=r"i\.json: field 'fx' \(focal length\) must be positive"):
        read_intrinsics(p)


def test_read_intrinsics_invalid_json_is_datafileerror(tmp_path):
    p = tmp_path / "i.json"
    p.write_text("{not json")
    with pytest.raises(DataFileError, match="not a readable intrinsics JSON"):
        read_intrinsics(p)


def test_intrinsics_roundtrip_with_distortion(tmp_path):
    intr = Intrinsics(64, 48, 50.0, 51.0, 32.0, 24.0, 0.001, {"model": "brown_conrady", "coeffs": [0, 0, 0, 0, 0]})
    write_intrinsics(tmp_path / "i.json", intr)
    assert read_intrinsics(tmp_path / "i.json") == intr


def test_read_capture_wrong_depth_dtype_8bit(tmp_path):
    cap = _capture()
    write_capture(cap, tmp_path / "c.png", tmp_path / "d.png", tmp_path / "i.json")
    cv2.imwrite(str(tmp_path / "d.png"), (cap.depth // 16).astype(np.uint8))
    with pytest.raises(CaptureError, match=r"d\.png: depth must be uint16 \(16-bit PNG\), got uint8"):
        read_capture(tmp_path / "c.png", tmp_path / "d.png", tmp_path / "i.json")


def test_read_capture_size_mismatch_names_both_files(tmp_path):
    cap = _capture()
    write_capture(cap, tmp_path / "c.png", tmp_path / "d.png", tmp_path / "i.json")
    cv2.imwrite(str(tmp_path / "d.png"), np.zeros((20, 30), np.uint16))
    with pytest.raises(CaptureError, match=r"c\.png is 32x24 but .*d\.png is 30x20"):
        read_capture(tmp_path / "c.png", tmp_path / "d.png", tmp_path / "i.json")


def test_read_capture_truncated_png(tmp_path):
    cap = _capture()
    write_capture(cap, tmp_path / "c.png", tmp_path / "d.png", tmp_path / "i.json")
    data = (tmp_path / "c.png").read_bytes()
    (tmp_path / "c.png").write_bytes(data[: len(data) // 3])
    with pytest.raises(DataFileError, match=r"c\.png: unreadable or truncated colour image"):
        read_capture(tmp_path / "c.png", tmp_path / "d.png", tmp_path / "i.json")


def test_read_capture_missing_file(tmp_path):
    with pytest.raises(DataFileError, match=r"nope\.png: colour image not found"):
        read_capture(tmp_path / "nope.png", tmp_path / "d.png", tmp_path / "i.json")


def test_capture_rejects_intrinsics_of_other_size():
    with pytest.raises(CaptureError, match="intrinsics say 10x10 but the images are 32x24"):
        Capture(np.zeros((24, 32, 3), np.uint8), np.zeros((24, 32), np.uint16), _intr(10, 10))
