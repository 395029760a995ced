"""sunkit.synth.crops: side-view zoom crops rendered window-only, thin rims over-represented."""

import numpy as np
import pandas as pd
import pytest

from sunkit.errors import ValidationError
from sunkit.io import rasterize_labels, read_capture, read_labels, read_samples
from sunkit.synth.crops import CropSpec, keep_plant, synthesize_side_crop, write_crop_set
from sunkit.synth.head import sample_head
from sunkit.synth.profiles import get_profile
from sunkit.synth.writer import VIEWS, plant_scene, synthesize_plant


def test_window_render_is_the_same_pixels_as_the_whole_image():
    # the geometry of a window is that of the same pixels of the whole image (labels and depth);
    # only the colour sensor's noise draws differ
    spec = CropSpec(seed=3, camera="d435")
    crop = synthesize_side_crop(spec, 0)
    full = synthesize_plant(3, 0, camera="d435").views[VIEWS.index("side")]
    x0, y0 = crop.origin
    s = crop.color.shape[0]
    h, w = full.render.geometry_id.shape
    ys, xs = slice(max(y0, 0), min(y0 + s, h)), slice(max(x0, 0), min(x0 + s, w))
    inside = (slice(ys.start - y0, ys.stop - y0), slice(xs.start - x0, xs.stop - x0))
    want = full.render.masks()[:, ys, xs]
    got = crop.masks[(slice(None), *inside)]
    assert want.shape == got.shape and want[1].any()
    assert (want == got).mean() > 0.999  # a ray on a triangle edge may round the other way
    assert crop.intrinsics.cx == pytest.approx(full.intrinsics().cx - x0)


def test_crop_is_square_around_the_head_with_grey_outside():
    crop = synthesize_side_crop(CropSpec(seed=5), 1)
    s = crop.color.shape[0]
    assert crop.color.shape == (s, s, 3) and crop.depth.shape == (s, s) and crop.masks.shape == (2, s, s)
    assert crop.masks[1].any() and crop.masks[0].any()
    ys, xs = np.nonzero(crop.masks.any(0))
    # the head box fills 1/1.75 .. 1/1.15 of the side (less where petals hide some of it)
    assert (max(ys.max() - ys.min(), xs.max() - xs.min()) + 1) / s < 1 / 1.15 + 0.02
    assert crop.thickness_mm > 0 and crop.diameter_mm > 0


def test_keep_plant_over_represents_thin_rims():
    spec = CropSpec(seed=11, thick_keep=0.3)
    prof = get_profile(spec.profile)
    kept, thin_all, thin_kept = 0, 0, 0
    for i in range(300):
        ss = np.random.SeedSequence(11, spawn_key=(i,))
        t = sample_head(np.random.default_rng(ss.spawn(5)[0]), prof).thickness_mm
        k = keep_plant(spec, i)
        assert k == keep_plant(spec, i)  # a function of (seed, index)
        thin_all += t < spec.thin_mm
        thin_kept += k and t < spec.thin_mm
        kept += k
    assert thin_kept == thin_all  # every thin rim is kept
    assert thin_kept / kept > thin_all / 300 + 0.1  # and thin rims are a larger share of the set
    assert all(keep_plant(CropSpec(seed=11), i) for i in range(20))


def test_plant_scene_is_the_plant_synthesize_plant_renders():
    scene = plant_scene(4, 2)
    sp = synthesize_plant(4, 2)
    assert scene.plant.head == sp.plant.head
    np.testing.assert_array_equal(scene.poses[1].C, sp.views[1].pose.C)


def test_write_crop_set_resumes_to_the_same_rows(tmp_path):
    spec = CropSpec(seed=2, camera="d435", thick_keep=0.5)
    one = write_crop_set(tmp_path / "one", 4, spec, progress=False)
    write_crop_set(tmp_path / "two", 2, spec, progress=False)
    two = write_crop_set(tmp_path / "two", 4, spec, progress=False)
    a, b = read_samples(one), read_samples(two)
    cols = ["plant_id", "index", "side_px", "origin_x", "origin_y", "thickness_mm", "edge_px"]
    pd.testing.assert_frame_equal(a[cols], b[cols])
    row = a.iloc[0]
    cap = read_capture(row.color, row.depth, row.intrinsics)
    masks = rasterize_labels(read_labels(row.labels), *cap.shape)
    assert masks[1].sum() == pytest.approx(float(row.edge_px), rel=0.1)
    with pytest.raises(ValidationError, match="another CropSpec"):
        write_crop_set(tmp_path / "one", 5, CropSpec(seed=3), progress=False)


def test_crop_spec_checks_its_fields():
    with pytest.raises(ValidationError, match="margin"):
        CropSpec(margin=(0.9, 1.2))
    with pytest.raises(ValidationError, match="thick_keep"):
        CropSpec(thick_keep=0.0)


def test_cli_synth_crops_writes_a_crop_set(tmp_path):
    from typer.testing import CliRunner

    from sunkit.cli import app

    res = CliRunner().invoke(app, ["synth-crops", str(tmp_path / "c"), "--crops", "1", "--seed", "9", "-q"])
    assert res.exit_code == 0, res.output
    df = read_samples(tmp_path / "c" / "samples.csv")
    assert len(df) == 1 and df.iloc[0]["view"] == "side"
    bad = CliRunner().invoke(app, ["synth-crops", str(tmp_path / "d"), "--thick-keep", "0"])
    assert bad.exit_code == 2 and "thick_keep" in bad.output


def test_write_crop_set_in_parallel_writes_the_same_bytes(tmp_path):
    spec = CropSpec(seed=4, camera="d435")
    one = read_samples(write_crop_set(tmp_path / "one", 3, spec, progress=False, chunk=2))
    two = read_samples(write_crop_set(tmp_path / "two", 3, spec, progress=False, chunk=2, workers=2))
    assert one["plant_id"].tolist() == two["plant_id"].tolist()
    for a, b in zip(one["color"], two["color"], strict=True):
        assert open(a, "rb").read() == open(b, "rb").read()
    with pytest.raises(ValidationError, match="workers"):
        write_crop_set(tmp_path / "three", 1, spec, workers=0)


def test_write_crop_set_never_shrinks_a_larger_set(tmp_path):
    spec = CropSpec(seed=6, camera="d435")
    csv = write_crop_set(tmp_path / "s", 2, spec, progress=False)
    before = csv.read_bytes()
    write_crop_set(tmp_path / "s", 1, spec, progress=False)
    assert csv.read_bytes() == before
