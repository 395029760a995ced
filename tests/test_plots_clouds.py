"""sunkit.plots point clouds: plotly stages and PCA frame, pyvista offscreen screenshot."""

import numpy as np
import pytest

from sunkit.errors import ValidationError
from sunkit.plots import plot_cloud, plot_cloud_stages, plot_pca_frame, screenshot_cloud, subsample_points


@pytest.fixture
def disc():
    rng = np.random.default_rng(0)
    r = 100.0 * np.sqrt(rng.uniform(0, 1, 2000))
    a = rng.uniform(0, 2 * np.pi, 2000)
    return np.column_stack([r * np.cos(a), r * np.sin(a), 600.0 + rng.normal(0, 1, 2000)])


def test_subsample_points_seeded_and_bounded(disc):
    a = subsample_points(disc, max_points=100, seed=1)
    assert a.size == 100 and np.array_equal(a, subsample_points(disc, max_points=100, seed=1))


def test_plot_cloud_subsamples_and_names_it(disc):
    fig = plot_cloud(disc, max_points=500)
    assert len(fig.data[0].x) == 500 and "500 of 2000" in fig.data[0].name


def test_plot_cloud_rgb_colors(disc):
    colors = np.zeros((disc.shape[0], 3), np.uint8)
    colors[:, 0] = 255
    fig = plot_cloud(disc, colors=colors, max_points=10)
    assert fig.data[0].marker.color[0] == "rgb(255,0,0)"


def test_plot_cloud_bad_shape_raises():
    with pytest.raises(ValidationError, match=r"\(N, 3\)"):
        plot_cloud(np.zeros((5, 2)))


def test_plot_cloud_stages_one_scene_per_stage(disc):
    fig = plot_cloud_stages({"raw": disc, "denoised": disc[:1500], "filled": disc[:1800]})
    assert [t.scene for t in fig.data] == ["scene", "scene2", "scene3"]


def test_plot_pca_frame_axes_lines(disc):
    axes = np.eye(3)
    fig = plot_pca_frame(disc, center_mm=disc.mean(axis=0), axes=axes, lengths_mm=[50.0, 40.0, 5.0])
    ax1 = [t for t in fig.data if t.name == "axis 1"][0]
    assert ax1.x[1] - ax1.x[0] == pytest.approx(50.0) and ax1.y[1] == pytest.approx(ax1.y[0])


def test_screenshot_cloud_returns_image(disc, tmp_path):
    img = screenshot_cloud(disc, tmp_path / "shot.png", window_size=(160, 120))
    assert img.shape == (120, 160, 3) and img.dtype == np.uint8 and (tmp_path / "shot.png").is_file()
    assert img.min() < 200  # something other than the white background was drawn


def test_plot_cloud_stages_flying_pixels_do_not_squash_the_view(disc):
    raw = np.vstack([disc, [[0.0, 0.0, 3500.0], [10.0, 5.0, 4000.0]]])  # two flying pixels metres behind
    fig = plot_cloud_stages({"raw": raw, "denoised": disc})
    for key in ("scene", "scene2"):
        lo, hi = fig.layout[key].zaxis.range
        assert hi - lo < 400.0 and lo < 600.0 < hi
    assert max(fig.data[0].z) < 1000.0 and "2 beyond the view" in fig.layout.annotations[0].text


def test_plot_cloud_clip_false_keeps_every_point(disc):
    raw = np.vstack([disc, [[0.0, 0.0, 3500.0]]])
    assert max(plot_cloud(raw, clip=False).data[0].z) == 3500.0
    assert plot_cloud(raw).layout.height == 600
