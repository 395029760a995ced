"""sunkit.synth.appearance: each shift changes the colours the way its docstring says."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
from seg_scenes import write_scene_set

from sunkit.io import read_color, read_samples
from sunkit.synth.appearance import SHIFTS, shift_image, write_shifted_copy


def _img():
    rng = np.random.default_rng(0)
    img = np.zeros((40, 60, 3), np.uint8)
    img[:, :30] = (200, 120, 20)  # a saturated orange
    img[:, 30:] = (40, 140, 60)  # a green
    return np.clip(img + rng.integers(-5, 6, img.shape), 0, 255).astype(np.uint8)


def _hue_deg(rgb):
    return cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV_FULL)[..., 0].astype(float) * 360 / 256


@pytest.mark.parametrize("shift", SHIFTS)
def test_every_shift_keeps_shape_and_type_and_changes_the_image(shift):
    amount = {"hue": 20, "white_balance": 0.15, "blur": 1.5, "noise": 8, "jpeg": 20, "gamma": 0.3}[shift]
    img = _img()
    out = shift_image(img, shift, amount, np.random.default_rng(1))
    assert out.shape == img.shape and out.dtype == np.uint8
    assert np.abs(out.astype(int) - img).mean() > 0.5


def test_hue_turns_by_the_amount_and_keeps_the_brightness():
    img = _img()
    out = shift_image(img, "hue", 20, np.random.default_rng(1))
    d = (_hue_deg(out) - _hue_deg(img) + 180) % 360 - 180
    assert abs(np.median(d[:, :30])) == pytest.approx(20, abs=2.5)
    assert np.median(d[:, :30]) == pytest.approx(np.median(d[:, 30:]), abs=2.5)  # one turn per image
    assert out.max(-1).mean() == pytest.approx(img.max(-1).mean(), abs=3)  # HSV value kept


def test_unknown_shift_is_refused():
    with pytest.raises(ValueError, match="shift"):
        shift_image(_img(), "sepia", 1, np.random.default_rng(0))


def test_the_copy_changes_only_the_colour_images(tmp_path):
    src = write_scene_set(tmp_path / "src", n=2).parent
    (src / "truth.csv").write_text("plant_id,diameter_mm,thickness_mm\np0,200,30\np1,210,31\n")
    out = write_shifted_copy(src, tmp_path / "out", shift="noise", amount=8.0, seed=3)
    a, b = read_samples(src / "samples.csv"), read_samples(out / "samples.csv")
    assert list(a["plant_id"]) == list(b["plant_id"])
    for col in ("depth", "intrinsics", "labels"):
        assert [Path(x).resolve() for x in a[col]] == [Path(x).resolve() for x in b[col]]
    for ca, cb in zip(a["color"], b["color"], strict=True):
        assert Path(ca).resolve() != Path(cb).resolve()
        assert read_color(ca).shape == read_color(cb).shape
        assert not np.array_equal(read_color(ca), read_color(cb))
    assert (out / "truth.csv").read_text() == (src / "truth.csv").read_text()
