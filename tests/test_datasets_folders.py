"""Dataset folders named by what they hold, folders of your own captures, a dataset in one line."""

from __future__ import annotations

import logging
import shutil
from pathlib import Path

import pytest

from sunkit.datasets import dataset_folder, describe_dataset, ensure_dataset, open_dataset
from sunkit.errors import DataFileError, ValidationError

SMALL = {"n_plants": 1, "seed": 0, "image_scale": 0.25}


def _snapshot(folder: Path) -> dict:
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


def _manifest(folder: Path, rows: str) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "samples.csv").write_text("plant_id,view,color,depth,intrinsics,labels\n" + rows)
    return folder


def test_dataset_folder_names_a_card_by_its_name(tmp_path):
    assert dataset_folder(tmp_path, "demo") == tmp_path / "demo"


def test_dataset_folder_names_parameters_by_what_differs_from_the_defaults(tmp_path):
    assert dataset_folder("data", {"n_plants": 3, "seed": 0, "image_scale": 0.5}) == Path("data/synth_n3_seed0_scale0.5")
    spelled_out = {"n_plants": 3, "seed": 0, "image_scale": 1.0, "camera": "mixed", "profile": "default"}
    assert dataset_folder("data", spelled_out) == Path("data/synth_n3_seed0")
    assert dataset_folder("data", {"n_plants": 2, "seed": 1, "camera": "d435", "split": "val", "first_plant": 4}) \
        == Path("data/synth_n2_seed1_camera-d435_split-val_from4")


def test_dataset_folder_gives_other_parameters_another_folder():
    three = dataset_folder("data", {"n_plants": 3, "seed": 0, "image_scale": 0.5})
    five = dataset_folder("data", {"n_plants": 5, "seed": 0, "image_scale": 0.5})
    other_seed = dataset_folder("data", {"n_plants": 3, "seed": 1, "image_scale": 0.5})
    assert len({three, five, other_seed}) == 3


def test_dataset_folder_rejects_unknown_parameters():
    with pytest.raises(ValidationError, match="unknown generator parameter"):
        dataset_folder("data", {"n_plants": 3, "seed": 0, "plants": 5})


def test_open_dataset_takes_a_folder_of_captures_as_it_is(tmp_path):
    folder = _manifest(tmp_path / "mine", "017,front,c/f.png,c/f_d.png,c/f.json,\n")
    before = _snapshot(folder)
    data = open_dataset(folder)
    assert data.samples == folder / "samples.csv" and data.measurements is None and data.truth is None
    assert not data.built and _snapshot(folder) == before
    (folder / "measurements.csv").write_text("plant_id,diameter_mm_1\n017,180\n")
    assert open_dataset(folder).measurements == folder / "measurements.csv"


def test_open_dataset_without_samples_csv_names_the_file(tmp_path):
    with pytest.raises(DataFileError, match=r"empty/samples.csv: not found"):
        open_dataset(tmp_path / "empty")


def test_describe_dataset_counts_plants_captures_and_labels(tmp_path):
    folder = _manifest(tmp_path / "mine", "p1,front,a.png,b.png,c.json,l.txt\np1,side,d.png,e.png,f.json,\n"
                                          "p2,front,g.png,h.png,i.json,\n")
    (folder / "truth.csv").write_text("plant_id,diameter_mm,thickness_mm\np1,180,30\n")
    line = describe_dataset(open_dataset(folder))
    assert line == (f"2 plants, 3 captures (1 labelled) in {folder}; reference measurements.csv: no; "
                    "truth.csv: yes")


def test_describe_dataset_says_one_plant(tmp_path):
    folder = _manifest(tmp_path / "one", "p1,front,a.png,b.png,c.json,\n")
    assert describe_dataset(open_dataset(folder)).startswith("1 plant, 1 capture (0 labelled)")


@pytest.mark.slow
def test_ensure_dataset_warns_that_generator_parameters_do_not_describe_real_captures(tmp_path, caplog):
    made = ensure_dataset(SMALL, tmp_path / "made")
    assert made.built and "(made now)" in describe_dataset(made)
    folder = Path(shutil.copytree(made.folder, tmp_path / "real"))
    (folder / "synth_params.json").unlink()  # no generator record: captures not made by sunkit
    with caplog.at_level(logging.WARNING, logger="sunkit.datasets"):
        again = ensure_dataset(dict(SMALL, n_plants=5), folder)
    assert not again.built and "holds no synth_params.json" in caplog.text
