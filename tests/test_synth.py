"""sunkit.synth: dataset contract, determinism, labels from geometry, cameras."""

import hashlib
import json

import numpy as np
import pandas as pd
import pytest

from sunkit.errors import ValidationError
from sunkit.io import rasterize_labels, read_capture, read_labels, read_measurements, read_samples
from sunkit.synth import generate_dataset, synthesize_plant
from sunkit.synth.camera import PRESETS, choose_preset
from sunkit.synth.profiles import get_profile

SCALE = 0.15  # 96x72 images for d435: fast


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    out = tmp_path_factory.mktemp("synth_ds")
    generate_dataset(out, n_plants=3, seed=5, camera="mixed", progress=False, image_scale=SCALE)
    return out


def _digest(folder):
    return {p.relative_to(folder).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def test_generate_dataset_same_seed_same_bytes(dataset, tmp_path):
    generate_dataset(tmp_path, n_plants=3, seed=5, camera="mixed", progress=False, image_scale=SCALE)
    assert _digest(tmp_path) == _digest(dataset)


def test_generate_dataset_other_seed_other_bytes(dataset, tmp_path):
    generate_dataset(tmp_path, n_plants=1, seed=6, camera="mixed", progress=False, image_scale=SCALE)
    a, b = _digest(tmp_path), _digest(dataset)
    assert a["captures/p0001_front_color.png"] != b["captures/p0001_front_color.png"]


def test_generate_dataset_plant_independent_of_count(dataset, tmp_path):
    generate_dataset(tmp_path, n_plants=1, seed=5, camera="mixed", progress=False, image_scale=SCALE)
    a, b = _digest(tmp_path), _digest(dataset)
    assert all(a[k] == b[k] for k in a if k.startswith("captures/"))


def test_generate_dataset_writes_contract_files(dataset):
    files = {p.relative_to(dataset).as_posix() for p in dataset.rglob("*") if p.is_file()}
    assert {"samples.csv", "truth.csv", "measurements.csv", "synth_params.json"} <= files
    assert len(files) == 4 + 3 * 2 * 4
    for stem in ("p0001_front", "p0003_side"):
        for suffix in ("color.png", "depth.png", "intrinsics.json", "labels.txt"):
            assert f"captures/{stem}_{suffix}" in files


def test_generate_dataset_samples_manifest_reads(dataset):
    df = read_samples(dataset / "samples.csv")
    assert list(df.view) == ["front", "side"] * 3
    assert set(df.split) <= {"train", "val"}
    assert {"camera", "distance_mm", "view_angle_deg"} <= set(df.columns)
    for row in df.itertuples():
        cap = read_capture(row.color, row.depth, row.intrinsics)
        assert cap.color.dtype == np.uint8 and cap.depth.dtype == np.uint16
        assert cap.intrinsics.depth_scale == 0.001


def test_generate_dataset_labels_are_yolo_seg(dataset):
    df = read_samples(dataset / "samples.csv")
    n_edge = 0
    for row in df.itertuples():
        inst = read_labels(row.labels, num_classes=2)
        for i in inst:
            assert i.conf is None and i.polygon.min() >= 0 and i.polygon.max() <= 1
        n_edge += sum(i.cls == 1 for i in inst)
    assert n_edge >= 1


def test_generate_dataset_measurements_near_truth(dataset):
    m = read_measurements(dataset / "measurements.csv")
    t = pd.read_csv(dataset / "truth.csv", dtype={"plant_id": str}).set_index("plant_id")
    m = m.set_index("plant_id").loc[t.index]
    assert (m.diameter_n == 3).all() and (m.thickness_n == 3).all()
    assert np.abs(m.diameter_mm - t.diameter_mm).max() < 4.0
    assert np.abs(m.thickness_mm - t.thickness_mm).max() < 2.0
    assert (m.diameter_sd_mm > 0).any()


def test_generate_dataset_records_parameters(dataset):
    p = json.loads((dataset / "synth_params.json").read_text())
    assert p["generator"]["seed"] == 5
    assert {"subpixel_px", "depth_scale", "grazing_start_deg"} <= set(p["depth_sensor_defaults"])
    assert set(p["cameras"]) == {"d435", "d455", "hd"}


def test_generate_dataset_fixed_split(tmp_path):
    generate_dataset(tmp_path, n_plants=1, seed=1, camera="d435", progress=False, image_scale=0.1, split="test")
    assert set(read_samples(tmp_path / "samples.csv").split) == {"test"}


@pytest.mark.parametrize("kw", [{"camera": "kinect"}, {"profile": "nope"}, {"split": "dev"}, {"n_plants": 0}])
def test_generate_dataset_bad_option_raises(tmp_path, kw):
    args = {"n_plants": 1, "seed": 0, "progress": False, **kw}
    with pytest.raises(ValidationError):
        generate_dataset(tmp_path, **args)


@pytest.fixture(scope="module")
def plant():
    return synthesize_plant(21, 0, camera="d435", image_scale=0.3)


def _head_frame_points(sp, view):
    """Exact 3-D points (head frame, mm) of every hit pixel of a view."""
    out = view.render
    p = view.preset
    v, u = np.mgrid[0 : p.height, 0 : p.width]
    z = np.where(np.isfinite(out.z_mm), out.z_mm, 0.0)
    pts_c = np.stack([(u - p.cx) / p.fx * z, (v - p.cy) / p.fy * z, z], -1)
    pts_w = pts_c @ view.pose.R_wc.T + view.pose.C
    return pts_w @ sp.plant.R_hw  # world -> head frame (R_hw orthonormal)


def test_render_class0_pixels_lie_on_disc_surface(plant):
    h = plant.plant.head
    for view in plant.views:
        m = view.render.masks()[0]
        if m.sum() < 20:
            continue
        q = _head_frame_points(plant, view)[m]
        rho2 = (q[:, 0] / h.a_mm) ** 2 + (q[:, 1] / h.b_mm) ** 2
        assert rho2.max() <= 1.0 + 1e-3
        np.testing.assert_allclose(q[:, 2], h.dome_mm * (1 - rho2), atol=0.05 + abs(h.dome_mm) * 0.02)


def test_render_class1_pixels_lie_on_rim_band(plant):
    h = plant.plant.head
    view = plant.views[1]
    m = view.render.masks()[1]
    assert m.sum() > 20
    q = _head_frame_points(plant, view)[m]
    assert q[:, 2].min() >= -h.thickness_mm - 0.05 and q[:, 2].max() <= 0.05
    rho = np.sqrt((q[:, 0] / h.a_mm) ** 2 + (q[:, 1] / h.b_mm) ** 2)
    assert rho.min() >= 1.0 - h.band_taper - 1e-3 and rho.max() <= 1.0 + 1e-3


def test_render_label_polygons_match_geometry_masks(plant):
    from sunkit.synth.writer import _label_instances

    for view in plant.views:
        masks = view.render.masks()
        raster = rasterize_labels(_label_instances(masks), view.preset.height, view.preset.width)
        for c in range(2):
            if masks[c].sum() < 200:
                continue
            iou = (raster[c] & masks[c]).sum() / (raster[c] | masks[c]).sum()
            assert iou > 0.85


def test_render_depth_is_z_of_geometry(plant):
    view = plant.views[0]
    m = view.render.masks()[0] & (view.depth > 0)
    err = view.depth[m].astype(float) - view.render.z_mm[m]
    assert np.median(np.abs(err)) < 5.0


def test_sample_view_angles_follow_profile():
    prof = get_profile("default")
    front, side = [], []
    for i in range(12):
        sp = synthesize_plant(3, i, camera="d435", image_scale=0.05)
        front.append(sp.views[0].pose.view_angle_deg)
        side.append(sp.views[1].pose.view_angle_deg)
        for v in sp.views:
            assert prof.distance_mm[0] <= v.pose.distance_mm <= prof.distance_mm[1] + 1
    assert max(front) <= 30.0 + 1e-6
    assert min(side) >= 60.0 - 1e-6 and max(side) <= 90.0 + 1e-6


def test_choose_preset_mixed_draws_every_camera():
    rng = np.random.default_rng(0)
    names = {choose_preset(rng, "mixed").name for _ in range(60)}
    assert names == set(PRESETS)



@pytest.mark.parametrize("profile", ["easy", "hard"])
def test_generate_dataset_other_profiles_write_labels(tmp_path, profile):
    generate_dataset(tmp_path, n_plants=2, seed=3, camera="d455", profile=profile, progress=False, image_scale=SCALE)
    df = read_samples(tmp_path / "samples.csv")
    assert len(df) == 4 and (df.disc_px.astype(int) > 0).any()
    assert json.loads((tmp_path / "synth_params.json").read_text())["profile"]["name"] == profile
