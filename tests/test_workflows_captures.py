"""``sunkit.workflows``: one row's masks to look at, and synthetic RealSense recordings of one plant."""

from __future__ import annotations

import numpy as np
import pytest

from sunkit.batch import masks_from_labels
from sunkit.datasets import ensure_dataset
from sunkit.errors import ValidationError
from sunkit.io import import_realsense, read_capture, read_samples
from sunkit.synth import synthesize_plant
from sunkit.workflows import read_capture_masks, write_demo_recordings


@pytest.fixture(scope="module")
def samples(tmp_path_factory):
    data = ensure_dataset({"n_plants": 1, "seed": 0, "image_scale": 0.25}, tmp_path_factory.mktemp("wfc") / "ds")
    return read_samples(data.samples)


def test_read_capture_masks_from_labels_are_the_measurements(samples):
    row = samples.iloc[1]
    capture, masks = read_capture_masks(row, masks="labels")
    assert capture.view == row["view"] and masks.dtype == bool and masks.shape == (2, *capture.shape)
    assert np.array_equal(masks, masks_from_labels(row["labels"], *capture.shape))


def test_read_capture_masks_labels_without_a_label_file_names_the_row(samples):
    row = samples.iloc[0].copy()
    row["labels"] = ""
    with pytest.raises(ValidationError, match=r"row 1 \(plant p0001, front view\) has no label file"):
        read_capture_masks(row, masks="labels")


def test_read_capture_masks_refuses_an_unknown_mask_source(samples):
    with pytest.raises(ValidationError, match="masks must be one of labels, model, got 'oracle'"):
        read_capture_masks(samples.iloc[0], masks="oracle")


@pytest.mark.slow
def test_read_capture_masks_from_the_model(samples):
    capture, masks = read_capture_masks(samples.iloc[0], masks="model")
    assert masks.dtype == bool and masks.shape == (2, *capture.shape)


@pytest.mark.slow
def test_write_demo_recordings_records_the_synthetic_plant_frame_by_frame(tmp_path):
    pytest.importorskip("pyrealsense2")
    demo = write_demo_recordings(tmp_path / "rec", plant_id="017", seed=3, n_frames=4, image_scale=0.25)
    plant = synthesize_plant(3, 0, camera="d435", image_scale=0.25)
    assert (demo.front.name, demo.side.name, demo.n_frames) == ("017_front.db3", "017_side.db3", 4)
    assert (demo.diameter_mm, demo.thickness_mm) == (plant.plant.head.diameter_mm, plant.plant.head.thickness_mm)
    result = import_realsense(demo.side, tmp_path / "out", plant_id="017", view="side", frames=4)
    rows = read_samples(result.samples_csv)
    captures = [read_capture(r.color, r.depth, r.intrinsics) for r in rows.itertuples()]
    view = next(v for v in plant.views if v.view == "side")
    assert all(np.array_equal(c.color, view.render.color) for c in captures)  # one scene ...
    assert len(captures) >= 2 and not np.array_equal(captures[0].depth, captures[1].depth)  # ... fresh depth noise
    assert captures[0].intrinsics.fx == pytest.approx(view.intrinsics().fx, rel=1e-6)


def test_write_demo_recordings_needs_two_frames(tmp_path):
    with pytest.raises(ValidationError, match="n_frames must be at least 2"):
        write_demo_recordings(tmp_path, n_frames=1)
