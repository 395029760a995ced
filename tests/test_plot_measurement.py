"""sunkit.plots.plot_measurement (plotly), plot_measurement_pyvista, and the cloud export (Open3D, PLY)."""

import json

import numpy as np
import pytest
from test_measure_helpers import front_head, side_head

from sunkit.cloud.export import (
    BACKGROUND,
    capture_cloud,
    from_open3d,
    save_cloud_ply,
    to_open3d,
    write_clouds,
)
from sunkit.errors import ValidationError
from sunkit.io import Capture
from sunkit.measure import measure_view
from sunkit.plots import measurement_scene, plot_measurement, plot_measurement_pyvista

WALL_MM = 3500  # a background wall 3.5 m away, as the flying pixels and far background of a real capture


def _with_wall(cap: Capture) -> Capture:
    depth = np.where(cap.depth == 0, WALL_MM, cap.depth).astype(np.uint16)
    color = np.full(cap.color.shape, 90, np.uint8)
    return Capture(color, depth, cap.intrinsics, plant_id="t", view=cap.view)


@pytest.fixture(scope="module")
def front():
    cap, masks = front_head(center=(0.0, 0.0, 600.0), axis=(0.0, 0.6, -1.0), r=100.0)  # the rim band in view
    cap = _with_wall(cap)
    return cap, masks, measure_view(cap, masks, view="front")


@pytest.fixture(scope="module")
def side():
    cap, masks = side_head(center=(0.0, 0.0, 900.0), towards_deg=20.0, r=100.0, t=30.0)
    cap = _with_wall(cap)
    return cap, masks, measure_view(cap, masks, view="side")


def _names(fig) -> list[str]:
    return [t.name for t in fig.data]


def test_plot_measurement_front_has_outline_ellipse_axis_and_chord(front):
    cap, masks, vm = front
    assert vm.status == "ok"
    names = _names(plot_measurement(cap, masks, vm))
    for name in ("outline (on model)", "ellipse", "circle", "head axis", "diameter chord", "disc_surface points"):
        assert name in names
    assert "band front plane" not in names


def test_plot_measurement_side_has_both_band_planes_and_thickness(side):
    cap, masks, vm = side
    assert vm.status == "ok" and np.isfinite(vm.thickness_mm)
    fig = plot_measurement(cap, masks, vm)
    names = _names(fig)
    for name in ("band front plane", "band back plane", "thickness", "head axis", "diameter chord"):
        assert name in names
    assert "band front plane (disc)" in names  # the translucent plane


def test_plot_measurement_chord_is_the_diameter_and_planes_the_thickness(side):
    cap, masks, vm = side
    fig = plot_measurement(cap, masks, vm)
    tr = {t.name: t for t in fig.data}
    chord = np.column_stack([tr["diameter chord"].x, tr["diameter chord"].y, tr["diameter chord"].z])
    assert np.linalg.norm(chord[1] - chord[0]) == pytest.approx(vm.diameter_mm, rel=1e-9)
    g = vm.geometry
    gap = abs(float(g.front_plane.signed_distance(g.back_plane.point_mm)[0]))
    thick = np.column_stack([tr["thickness"].x, tr["thickness"].y, tr["thickness"].z])
    assert abs((thick[1] - thick[0]) @ g.front_plane.normal) == pytest.approx(gap, rel=1e-6)


def test_plot_measurement_axis_ranges_confined_to_the_head(front):
    cap, masks, vm = front
    fig = plot_measurement(cap, masks, vm)
    scene = fig.layout.scene
    centre = vm.geometry.ellipse.centre_mm
    half = 1.5 * vm.diameter_mm / 2 + 20.0
    for i, ax in enumerate((scene.xaxis, scene.yaxis, scene.zaxis)):
        lo, hi = ax.range
        assert lo == pytest.approx(centre[i] - half) and hi == pytest.approx(centre[i] + half)
    assert scene.zaxis.range[1] < WALL_MM - 2000  # the wall 3.5 m away does not stretch the view
    points = [t for t in fig.data if t.name.endswith("points")]
    assert points and all(max(t.z) <= scene.zaxis.range[1] for t in points)
    assert measurement_scene(cap, masks, vm).n_cloud_outside > 10000  # the wall, left out


def test_plot_measurement_camera_oblique_and_height(front):
    cap, masks, vm = front
    fig = plot_measurement(cap, masks, vm)
    eye = fig.layout.scene.camera.eye
    assert abs(eye.x - eye.y) > 0.5 and fig.layout.height == 600
    assert fig.layout.scene.aspectmode == "cube"


def test_plot_measurement_decimates_keeping_the_mask_points_first(front):
    cap, masks, vm = front
    scene = measurement_scene(cap, masks, vm, max_points=3000)
    n_mask = int((capture_cloud(cap, masks).classes != BACKGROUND).sum())
    assert len(scene.cloud) == 3000 and n_mask > 1500
    assert int((scene.cloud.classes != BACKGROUND).sum()) >= 1500


def test_plot_measurement_reads_a_geometry_file(front, tmp_path):
    cap, masks, vm = front
    path = tmp_path / "1.json"
    path.write_text(json.dumps({"row": 1, "fingerprint": "x", "record": vm.to_dict(), "geometry": vm.geometry.to_dict()}))
    from_file = plot_measurement(None, None, path)
    assert "ellipse" in _names(from_file) and not any(n.startswith("scene points") for n in _names(from_file))
    assert from_file.layout.scene.xaxis.range == plot_measurement(cap, masks, vm).layout.scene.xaxis.range


def test_plot_measurement_from_geometry_alone(side):
    _, _, vm = side
    fig = plot_measurement(None, None, vm.geometry)
    assert {"band front plane", "band back plane", "thickness"} <= set(_names(fig))


def test_plot_measurement_rejects_other_types():
    with pytest.raises(ValidationError, match="ViewMeasurement"):
        plot_measurement(None, None, {"view": "front"})


def test_plot_measurement_pyvista_screenshot_offscreen(side, tmp_path):
    cap, masks, vm = side
    path = plot_measurement_pyvista(cap, masks, vm, screenshot=tmp_path / "s.png", window_size=(240, 180))
    from PIL import Image

    img = np.asarray(Image.open(path).convert("RGB"))
    assert path == tmp_path / "s.png" and img.shape == (180, 240, 3)
    assert (img.min(axis=2) < 200).mean() > 0.01  # something besides the white background was drawn


def test_capture_cloud_drops_flying_pixels_and_classes_points(front):
    cap, masks, _ = front
    kept = capture_cloud(cap, masks, flying_mm=20.0)
    every = capture_cloud(cap, masks, flying_mm=None)
    assert len(every) == int((cap.depth > 0).sum()) and len(kept) < len(every)
    # the head's rim against the wall is a 2.9 m jump: no kept point lies between head and wall
    z = kept.points_mm[:, 2]
    assert not ((z > 700) & (z < WALL_MM - 50)).any()
    assert set(np.unique(kept.classes)) == {BACKGROUND, 0, 1}


def test_save_cloud_ply_round_trip(front, tmp_path):
    o3d = pytest.importorskip("open3d")
    cap, masks, _ = front
    path = save_cloud_ply(cap, masks, tmp_path / "clouds" / "head.ply", region="head")
    back = o3d.io.read_point_cloud(str(path))
    pts, colors = from_open3d(back)
    head = capture_cloud(cap, masks).region("head")
    assert np.array_equal(pts, head.points_mm) and np.array_equal(colors, head.colors)


def test_write_clouds_one_file_per_region(front, tmp_path):
    o3d = pytest.importorskip("open3d")
    cap, masks, _ = front
    files = write_clouds(cap, masks, tmp_path, stem="p1_front")
    assert set(files) == {"scene", "disc_surface", "disc_edge"}
    counts = {k: len(o3d.io.read_point_cloud(str(p)).points) for k, p in files.items()}
    cloud = capture_cloud(cap, masks)
    assert counts["scene"] == len(cloud) and counts["disc_surface"] == int((cloud.classes == 0).sum())


def test_to_open3d_round_trip_and_shape_check():
    pytest.importorskip("open3d")
    pts = np.array([[1.0, 2.0, 600.0], [-3.5, 0.25, 612.0]])
    pcd = to_open3d(pts, np.array([[255, 0, 0], [0, 128, 255]], np.uint8))
    back, colors = from_open3d(pcd)
    assert np.array_equal(back, pts) and colors.tolist() == [[255, 0, 0], [0, 128, 255]]
    with pytest.raises(ValidationError, match=r"\(N, 3\)"):
        to_open3d(np.zeros((4, 2)))


def test_save_cloud_ply_mask_region_needs_masks(front, tmp_path):
    cap, _, _ = front
    with pytest.raises(ValidationError, match="needs the class masks"):
        save_cloud_ply(cap, None, tmp_path / "x.ply", region="disc_edge")
