"""The notebooks: committed clean, and executed top to bottom with small parameters (papermill).

The ``.ipynb`` files are the source people edit (in JupyterLab); they are committed without outputs
or execution counts, with their first code cell tagged ``parameters``.

Each notebook runs offline on the CPU in a fresh kernel with its ``parameters`` cell overridden to
write under a temporary folder; a cell that raises fails the test, and each notebook must leave the
files its last steps write. The synthetic dataset and one measurement run (label masks) are made once
per test worker and shared by the notebooks that only read them (03-06, given the shared dataset's
parameters so that ``ensure_dataset`` reuses it; 05 opens the folder as its ``data_dir`` and reuses
the run with ``masks="labels"``); 00-02 and 07 make their own, as a user would (07 from synthetic
RealSense recordings). ``tests/test_notebooks_optional.py`` runs 00 and 05 on captures alone.

A notebook whose sunkit API is not available is skipped with a reason that names the missing
function, never run against a stand-in.
"""

from __future__ import annotations

import importlib
from pathlib import Path

import pytest

papermill = pytest.importorskip("papermill")

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOK_DIR = ROOT / "notebooks"
CELL_TIMEOUT_S = 240  # per cell; the whole notebook suite takes a few minutes on 2 cores
MAX_CODE_LINES = 15  # a longer step belongs in a sunkit function
STRIP_COMMAND = ".venv/bin/jupyter nbconvert --clear-output --inplace notebooks/*.ipynb"

# small shared data: 3 plants at half resolution
SHARED = {"n_plants": 3, "seed": 0, "image_scale": 0.5}

# notebook -> (sunkit functions its cells call, parameter overrides (paths relative to tmp), files it writes)
CASES = {
    "00_quickstart.ipynb": (
        ["sunkit.datasets:ensure_dataset", "sunkit.datasets:dataset_folder", "sunkit.workflows:ensure_measurement",
         "sunkit.workflows:read_capture_masks", "sunkit.evaluation:evaluate_run"],
        {"out_root": "{tmp}/00"},  # the default: the demo card (4 plants), checksum-verified, model masks
        ["00/data/demo/samples.csv", "00/measure/demo_model/plants.csv", "00/evaluate/demo_model/metrics.csv",
         "00/evaluate/demo_model/report.html"],
    ),
    "01_data_and_synthesis.ipynb": (
        ["sunkit.synth:generate_dataset", "sunkit.plots:plot_capture_preview", "sunkit.io:read_measurements"],
        {"n_plants": 2, "image_scale": 0.5, "out_root": "{tmp}/01"},
        ["01/data/samples.csv", "01/data/truth.csv"],
    ),
    "02_train_segmentation.ipynb": (
        ["sunkit.datasets:ensure_dataset", "sunkit.seg.train:train", "sunkit.seg.train_config:TrainConfig",
         "sunkit.seg.complexity:model_info",
         "sunkit.seg.ablation:run_ablation", "sunkit.seg.ablation:AblationRecipe", "sunkit.seg.ablation:PAPER_TABLE"],
        # one variant in the smoke ablation keeps CI short; the notebook's default trains two
        {"n_plants": 2, "image_scale": 0.25, "imgsz": 64, "epochs": 1, "batch": 2, "max_batches": 1,
         "ablation_variants": ["mbla-yolo"], "ablation_csv": None, "data_dir": "{tmp}/02/data",
         "out_root": "{tmp}/02"},
        ["02/train/results.csv", "02/ablation/ablation.csv"],
    ),
    "03_inference_to_point_clouds.ipynb": (
        ["sunkit.datasets:ensure_dataset", "sunkit.cloud:back_project", "sunkit.cloud:depth_inliers",
         "sunkit.cloud:fill", "sunkit.cloud:standardize_pose", "sunkit.cloud:fit_height_surface"],
        {**SHARED, "data_dir": "{data}", "out_root": "{tmp}/03"},
        ["03/filled.png"],
    ),
    "04_measurement_dual_view.ipynb": (
        ["sunkit.datasets:ensure_dataset", "sunkit.workflows:ensure_measurement", "sunkit.measure:measure_view",
         "sunkit.measure:fuse_plant"],
        {**SHARED, "data_dir": "{data}", "run_dir": "{tmp}/04/measure"},
        ["04/measure/plants.csv", "04/measure/views.csv"],
    ),
    "05_residual_analysis.ipynb": (
        ["sunkit.datasets:open_dataset", "sunkit.workflows:ensure_measurement", "sunkit.evaluation:evaluate_run"],
        {"data_dir": "{data}", "run_dir": "{run}", "masks": "labels", "eval_dir": "{tmp}/05", "n_boot": 50,
         "out_root": "{tmp}/05_root"},
        ["05/metrics.csv", "05/report.html", "05/pairs.csv"],
    ),
    "06_interval_statistics.ipynb": (
        ["sunkit.datasets:ensure_dataset", "sunkit.workflows:ensure_measurement", "sunkit.stats:metrics_table",
         "sunkit.stats:compare_with_paper"],
        {**SHARED, "data_dir": "{data}", "run_dir": "{run}", "n_boot": 50},
        [],
    ),
    "07_your_own_captures.ipynb": (
        ["pyrealsense2:recorder", "sunkit.io.realsense:write_recording", "sunkit.workflows:write_demo_recordings",
         "sunkit.workflows:read_capture_masks", "sunkit.datasets:open_dataset"],
        {"out_root": "{tmp}/07"},  # the default: synthetic recordings of one plant, 3 frames per view, model masks
        ["07/recordings/017_front.db3", "07/captures/samples.csv", "07/measure/plants.csv",
         "07/measure/observations.csv"],
    ),
}


def _missing(needs: list[str]) -> list[str]:
    out = []
    for spec in needs:
        mod, attr = spec.split(":")
        try:
            module = importlib.import_module(mod)
        except ImportError:
            out.append(f"{mod} (module)")
            continue
        if not hasattr(module, attr):
            out.append(f"{mod}.{attr}")
    return out


@pytest.fixture(scope="module")
def shared_run(tmp_path_factory):
    """One small dataset and one measurement run, shared by notebooks 03-06."""
    if _missing(["sunkit.datasets:ensure_dataset", "sunkit.workflows:ensure_measurement"]):
        return None
    from sunkit.datasets import ensure_dataset
    from sunkit.workflows import ensure_measurement

    base = tmp_path_factory.mktemp("nb_shared")
    data = ensure_dataset(SHARED, base / "data")
    ensure_measurement(data, base / "measure", masks="labels")
    return {"data": str(data.folder), "run": str(base / "measure")}


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(CASES))
def test_notebook_executes(name, tmp_path, shared_run):
    needs, overrides, produces = CASES[name]
    missing = _missing(needs)
    if missing:
        pytest.skip(f"{name}: sunkit API not available yet: {', '.join(missing)}")
    fill = {"tmp": str(tmp_path), **(shared_run or {})}
    params = {k: v.format(**fill) if isinstance(v, str) else v for k, v in overrides.items()}
    papermill.execute_notebook(
        str(NOTEBOOK_DIR / name), str(tmp_path / name), parameters=params, cwd=str(NOTEBOOK_DIR),
        kernel_name="python3", execution_timeout=CELL_TIMEOUT_S, progress_bar=False, log_output=False,
    )
    for rel in produces:
        assert (tmp_path / rel).is_file(), f"{name} did not write {rel}"


def _read(name: str):
    nbformat = pytest.importorskip("nbformat")
    return nbformat.read(NOTEBOOK_DIR / name, as_version=4)


def test_notebooks_are_valid():
    nbformat = pytest.importorskip("nbformat")
    for name in CASES:
        nbformat.validate(_read(name))


def test_notebooks_first_code_cell_is_tagged_parameters():
    for name in CASES:
        first = next(c for c in _read(name).cells if c.cell_type == "code")
        assert "parameters" in first.metadata.get("tags", []), (
            f"{name}: tag its first code cell 'parameters' (JupyterLab: property inspector, cell tags)")


def test_notebooks_are_stripped_of_outputs():
    dirty = []
    for name in CASES:
        cells = [c for c in _read(name).cells if c.cell_type == "code"]
        if any(c.get("outputs") or c.get("execution_count") is not None for c in cells):
            dirty.append(name)
    assert not dirty, (f"notebooks committed with outputs or execution counts: {', '.join(dirty)}; "
                       f"strip them with `{STRIP_COMMAND}` (from the repository root)")


def test_notebooks_start_with_a_title():
    for name in CASES:
        first = _read(name).cells[0]
        assert first.cell_type == "markdown" and first.source.startswith("# "), f"{name}: starts without a title"


def test_notebook_code_cells_are_short():
    long = [f"{name} cell {i} ({n} lines)" for name in CASES for i, c in enumerate(_read(name).cells)
            if c.cell_type == "code" and (n := len(c.source.splitlines())) > MAX_CODE_LINES]
    assert not long, f"code cells over {MAX_CODE_LINES} lines (move the step into a sunkit function): {long}"


def test_notebooks_cover_every_notebook_in_folder():
    assert sorted(p.name for p in NOTEBOOK_DIR.glob("[0-9][0-9]_*.ipynb")) == sorted(CASES)


def test_notebooks_parameters_parse_for_papermill():
    from papermill.translators import PythonTranslator

    for name in CASES:
        first = next(c for c in _read(name).cells if c.cell_type == "code")
        names = [p.name for p in PythonTranslator.inspect(first)]
        assert len(names) == len(first.source.splitlines()), f"{name}: parameters {names}"


def test_notebook_cases_override_every_output_path():
    """The executed notebooks write only under the test's temporary folder, never into runs/."""
    from papermill.translators import PythonTranslator

    for name, (_, overrides, _) in CASES.items():
        first = next(c for c in _read(name).cells if c.cell_type == "code")
        paths = {p.name for p in PythonTranslator.inspect(first) if p.default.strip("\"'").startswith("../runs")}
        assert paths <= set(overrides), f"{name}: {sorted(paths - set(overrides))} not overridden"
