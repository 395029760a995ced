"""``sunkit.workflows.ensure_measurement``: the notebooks' "measure this dataset" step."""

import shutil
from pathlib import Path

import pandas as pd
import pytest

from sunkit.batch import run_measure
from sunkit.datasets import ensure_dataset
from sunkit.errors import DataFileError
from sunkit.stats import read_plants
from sunkit.workflows import ensure_measurement


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    """Two plants at quarter resolution, and one plain ``run_measure`` of them to compare with."""
    base = tmp_path_factory.mktemp("wf")
    data = ensure_dataset({"n_plants": 2, "seed": 0, "image_scale": 0.25}, base / "data")
    run_measure(data.samples, base / "direct", masks="labels", progress=False)
    return data, base / "direct"


def _mtimes(folder: Path) -> dict:
    return {p.name: p.stat().st_mtime_ns for p in folder.iterdir() if p.is_file()}


def test_ensure_measurement_runs_like_run_measure(small, tmp_path):
    data, direct = small
    run = ensure_measurement(data, tmp_path / "run")
    assert not run.reused and run.folder == tmp_path / "run"
    for name in ("views.csv", "plants.csv"):
        assert (run.folder / name).read_bytes() == (direct / name).read_bytes(), name
    pd.testing.assert_frame_equal(run.plants, read_plants(direct / "plants.csv"))
    assert list(run.views["plant_id"]) == ["p0001", "p0001", "p0002", "p0002"]


def test_ensure_measurement_reuses_the_same_run_untouched(small, tmp_path):
    data, direct = small
    folder = Path(shutil.copytree(direct, tmp_path / "run"))
    before = _mtimes(folder)
    run = ensure_measurement(data.folder, folder)  # a dataset folder works as well as DatasetPaths
    assert run.reused and _mtimes(folder) == before
    pd.testing.assert_frame_equal(run.plants, read_plants(direct / "plants.csv"))
    assert ensure_measurement(data.samples, folder).reused  # and so does its samples.csv


def test_ensure_measurement_reruns_when_options_or_data_change(small, tmp_path):
    data, direct = small
    folder = Path(shutil.copytree(direct, tmp_path / "run"))
    mean = ensure_measurement(data, folder, fuse="mean")
    assert not mean.reused and ensure_measurement(data, folder, fuse="mean").reused
    one = ensure_dataset({"n_plants": 1, "seed": 0, "image_scale": 0.25},
                         Path(shutil.copytree(data.folder, tmp_path / "data")))
    rerun = ensure_measurement(one, folder, fuse="mean")
    assert not rerun.reused and list(rerun.plants["plant_id"]) == ["p0001"]


def test_ensure_measurement_needs_the_dataset(tmp_path):
    with pytest.raises(DataFileError, match="ensure_dataset"):
        ensure_measurement(tmp_path / "nothing", tmp_path / "run")
    assert not (tmp_path / "run").exists()
