"""Notebooks 00 and 05 on a folder of captures alone: no labels, no measurements.csv, no truth.csv.

A user's own folder holds ``samples.csv`` and the captures, maybe label files, and maybe calliper
readings (``measurements.csv``); only synthetic data has ``truth.csv``. Both notebooks must run on
such a folder with their default masks (the model): the measurement steps run, and every step that
compares with the reference prints why it is skipped instead of failing. With ``measurements.csv``
but no ``truth.csv``, 05 evaluates against the reference and writes no truth table.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import pandas as pd
import pytest

papermill = pytest.importorskip("papermill")
nbformat = pytest.importorskip("nbformat")

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOK_DIR = ROOT / "notebooks"
CELL_TIMEOUT_S = 240
SKIP_MESSAGE = "skipped: this step needs measurements.csv, the manual reference"
EXPLAINED = "has no measurements.csv (plant_id, diameter_mm_1, ..., thickness_mm_1, ...: "


def _captures_only(source: Path, dest: Path) -> Path:
    """A copy of ``source``'s captures with a samples.csv of the required columns only (no labels)."""
    samples = pd.read_csv(source / "samples.csv", dtype=str, keep_default_na=False)
    dest.mkdir(parents=True)
    for column in ("color", "depth", "intrinsics"):
        for path in samples[column]:
            target = dest / "captures" / Path(path).name
            target.parent.mkdir(exist_ok=True)
            shutil.copy2(source / path, target)  # paths are relative to the manifest's folder
        samples[column] = [f"captures/{Path(p).name}" for p in samples[column]]
    samples[["plant_id", "view", "color", "depth", "intrinsics"]].to_csv(dest / "samples.csv", index=False)
    return dest


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory):
    from sunkit.datasets import ensure_dataset

    return ensure_dataset({"n_plants": 2, "seed": 3, "image_scale": 0.5}, tmp_path_factory.mktemp("nb_opt") / "ds")


def _run(name: str, tmp_path: Path, **parameters) -> list[str]:
    """Execute a notebook with these parameters; the text of its stream outputs, one entry per cell."""
    out = tmp_path / name
    papermill.execute_notebook(
        str(NOTEBOOK_DIR / name), str(out), parameters=parameters, cwd=str(NOTEBOOK_DIR), kernel_name="python3",
        execution_timeout=CELL_TIMEOUT_S, progress_bar=False, log_output=False,
    )
    cells = nbformat.read(out, as_version=4).cells
    return ["".join(o.get("text", "") for o in c.get("outputs", []) if o.get("output_type") == "stream")
            for c in cells if c.cell_type == "code"]


def _errors(name: str, tmp_path: Path) -> list[str]:
    cells = nbformat.read(tmp_path / name, as_version=4).cells
    return [o["ename"] for c in cells if c.cell_type == "code" for o in c.get("outputs", [])
            if o.get("output_type") == "error"]


@pytest.mark.slow
def test_residual_notebook_on_captures_alone_measures_and_skips_the_agreement(synthetic, tmp_path):
    folder = _captures_only(synthetic.folder, tmp_path / "mine")
    streams = _run("05_residual_analysis.ipynb", tmp_path, data_dir=str(folder), out_root=str(tmp_path / "out"),
                   n_boot=20)
    assert not _errors("05_residual_analysis.ipynb", tmp_path)
    assert "2 plants, 4 captures (0 labelled)" in "".join(streams)
    skipped = [s for s in streams if SKIP_MESSAGE in s]
    assert len(skipped) == 9, streams  # every cell that compares with the reference, and only those
    assert sum(EXPLAINED in s for s in streams) == 1  # what is missing, said once
    run = tmp_path / "out" / "measure" / "mine_model"
    assert len(pd.read_csv(run / "plants.csv")) == 2
    assert not (tmp_path / "out" / "evaluate").exists()  # nothing evaluated, nothing written
    assert sorted(p.name for p in folder.iterdir()) == ["captures", "samples.csv"]  # the folder is not changed


@pytest.mark.slow
def test_residual_notebook_with_a_reference_but_no_truth_evaluates(synthetic, tmp_path):
    folder = _captures_only(synthetic.folder, tmp_path / "mine")
    shutil.copy2(synthetic.measurements, folder / "measurements.csv")
    streams = _run("05_residual_analysis.ipynb", tmp_path, data_dir=str(folder), out_root=str(tmp_path / "out"),
                   n_boot=20)
    assert not _errors("05_residual_analysis.ipynb", tmp_path)
    assert not any(SKIP_MESSAGE in s or EXPLAINED in s for s in streams)
    evaluated = tmp_path / "out" / "evaluate" / "mine_model"
    assert (evaluated / "metrics.csv").is_file() and (evaluated / "report.html").is_file()
    assert not (evaluated / "metrics_truth.csv").exists()


@pytest.mark.slow
def test_quickstart_on_captures_alone_measures_and_skips_the_agreement(synthetic, tmp_path):
    folder = _captures_only(synthetic.folder, tmp_path / "mine")
    streams = _run("00_quickstart.ipynb", tmp_path, data_dir=str(folder), out_root=str(tmp_path / "out"))
    assert not _errors("00_quickstart.ipynb", tmp_path)
    text = "".join(streams)
    assert f"your folder {folder}: card, n_plants, seed and image_scale are not used" in text
    assert sum(SKIP_MESSAGE in s for s in streams) == 2 and sum(EXPLAINED in s for s in streams) == 1
    assert len(pd.read_csv(tmp_path / "out" / "measure" / "mine_model" / "plants.csv")) == 2
