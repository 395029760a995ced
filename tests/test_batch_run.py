"""``run_measure``: contract tables, determinism, resume (also after kill -9), provenance, options."""

from __future__ import annotations

import inspect
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pandas as pd
import pytest

import sunkit.batch.capture as capture
from sunkit.batch import (
    DEFAULT_MASKS,
    PLANT_COLUMNS,
    VIEW_COLUMNS,
    code_fingerprint,
    format_table,
    read_shards,
    run_measure,
)
from sunkit.errors import ManifestError, ValidationError
from sunkit.provenance import hash_file

sys.path.insert(0, str(Path(__file__).parent))
import batch_helpers as bh  # noqa: E402
from batch_helpers import clean_run, dataset  # noqa: E402, F401  (fixtures)


def test_run_measure_views_have_contract_columns_in_manifest_order(clean_run, dataset):
    views = pd.read_csv(clean_run / "views.csv", dtype=str, keep_default_na=False)
    manifest = bh.read_manifest(dataset)
    assert tuple(views.columns[: len(VIEW_COLUMNS)]) == VIEW_COLUMNS
    assert list(views["plant_id"] + "/" + views["view"]) == list(manifest["plant_id"] + "/" + manifest["view"])
    assert (views["status"] == "ok").all(), views["error"].tolist()
    assert list(views.columns[-2:]) == ["split", "site"]  # manifest extras carried through
    assert (views["site"] == "field-a").all()


def test_run_measure_plants_have_contract_columns(clean_run):
    plants = pd.read_csv(clean_run / "plants.csv", dtype=str, keep_default_na=False)
    assert tuple(plants.columns[: len(PLANT_COLUMNS)]) == PLANT_COLUMNS
    assert list(plants["plant_id"]) == [p[0] for p in bh.PLANTS]
    assert (plants["status"] == "ok").all()
    assert (plants["n_views"] == "2").all()
    assert (plants["diameter_mm"] != "").all() and (plants["thickness_mm"] != "").all()


def test_run_measure_returns_what_it_writes(dataset, tmp_path):
    views, plants = run_measure(dataset, tmp_path, masks="labels", progress=False)
    assert (tmp_path / "views.csv").read_text() == format_table(views)
    assert (tmp_path / "plants.csv").read_text() == format_table(plants)


def test_run_measure_rerun_is_byte_identical(clean_run, dataset, tmp_path):
    run_measure(dataset, tmp_path, masks="labels", progress=False)
    assert bh.table_bytes(tmp_path) == bh.table_bytes(clean_run)


def test_run_measure_resume_measures_nothing_when_finished(clean_run, dataset, tmp_path, monkeypatch):
    run_measure(dataset, tmp_path, masks="labels", progress=False)
    calls = []
    real = capture._capture_masks
    monkeypatch.setattr(capture, "_capture_masks", lambda *a, **k: calls.append(a) or real(*a, **k))
    run_measure(dataset, tmp_path, masks="labels", progress=False, resume=True)
    assert calls == []
    assert bh.table_bytes(tmp_path) == bh.table_bytes(clean_run)


def test_run_measure_resume_remeasures_a_changed_capture(dataset, tmp_path, monkeypatch):
    data = tmp_path / "data"
    csv = bh.write_dataset(data)
    out = tmp_path / "out"
    run_measure(csv, out, masks="labels", progress=False)
    front, masks = bh.render_front(110.0, 500.0)  # p2's front view replaced by another disc
    bh.write_capture(front, data / "p2_front_color.png", data / "p2_front_depth.png", data / "p2_front.json")
    bh.write_labels(data / "p2_front.txt", bh.labels_from_masks(masks))
    calls = []
    real = capture._capture_masks
    monkeypatch.setattr(capture, "_capture_masks", lambda *a, **k: calls.append(k["plant_id"]) or real(*a, **k))
    run_measure(csv, out, masks="labels", progress=False, resume=True)
    assert calls == ["p2"]
    fresh = tmp_path / "fresh"
    run_measure(csv, fresh, masks="labels", progress=False)
    assert bh.table_bytes(out) == bh.table_bytes(fresh)


_SLOW_RUN = textwrap.dedent(
    """
    import sys, time
    import sunkit.measure as m
    real = m.measure_view
    def slow(*args, **kwargs):
        time.sleep(0.5)
        return real(*args, **kwargs)
    m.measure_view = slow
    from sunkit.batch import run_measure
    run_measure(sys.argv[1], sys.argv[2], masks="labels", progress=False)
    """
)


def test_run_measure_resume_after_kill9_is_byte_identical(clean_run, dataset, tmp_path):
    out = tmp_path / "killed"
    proc = subprocess.Popen([sys.executable, "-c", _SLOW_RUN, str(dataset), str(out)])
    try:
        deadline = time.monotonic() + 120
        while len(list((out / ".shards").glob("*.json"))) < 2:
            assert proc.poll() is None, "the run ended before it could be killed"
            assert time.monotonic() < deadline, "no shard written within 120 s"
            time.sleep(0.02)
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL
    done = len(read_shards(out))
    assert 2 <= done < 8
    assert not (out / "views.csv").exists()
    run_measure(dataset, out, masks="labels", progress=False, resume=True)
    assert bh.table_bytes(out) == bh.table_bytes(clean_run)
    provenance = json.loads((out / "provenance.json").read_text())
    assert provenance["extra"]["n_reused"] == done


def test_run_measure_model_missing_weights_raises(dataset, tmp_path):
    from sunkit.errors import DataFileError

    with pytest.raises(DataFileError, match="model weights not found"):
        run_measure(dataset, tmp_path, progress=False, masks="model", weights=tmp_path / "absent.pt")


def test_run_measure_masks_default_is_the_model(dataset, tmp_path):
    from sunkit.errors import DataFileError

    assert DEFAULT_MASKS == "model"
    assert inspect.signature(run_measure).parameters["masks"].default == DEFAULT_MASKS
    with pytest.raises(DataFileError, match="model weights not found"):  # the model's path, not the labels'
        run_measure(dataset, tmp_path, progress=False, weights=tmp_path / "absent.pt")


def test_code_fingerprint_hashes_sources_that_exist():
    import sunkit
    import sunkit.batch.run as run

    root = Path(sunkit.__file__).resolve().parent
    assert "batch" in run._CODE_PARTS
    assert all((root / part).is_dir() for part in run._CODE_PARTS)
    assert code_fingerprint() == code_fingerprint()


def test_run_measure_writes_provenance(dataset, tmp_path):
    run_measure(dataset, tmp_path, masks="labels", progress=False, fuse="max", command=["sunkit", "measure", "x"])
    record = json.loads((tmp_path / "provenance.json").read_text())
    assert record["inputs"]["manifest"] == {str(dataset): hash_file(dataset)}
    color = str(dataset.parent / "p1_front_color.png")
    assert record["inputs"]["captures"][color] == hash_file(color)
    assert len(record["inputs"]["captures"]) == 32  # 8 captures x (colour, depth, intrinsics, labels)
    assert record["parameters"]["fuse"] == "max"
    assert record["parameters"]["masks"] == "labels"
    assert record["command"] == "sunkit measure x"
    assert record["finished_at"] is not None
    assert record["versions"]["numpy"] and record["versions"]["open3d"]


def test_run_measure_records_the_resolved_config(dataset, tmp_path):
    from sunkit.measure import MeasureConfig

    config = MeasureConfig(stray_margin=0.5)
    run_measure(dataset, tmp_path, masks="labels", progress=False, config=config)
    record = json.loads((tmp_path / "provenance.json").read_text())
    assert record["parameters"]["measure_config"] == config.to_dict()
    run_measure(dataset, tmp_path / "default", masks="labels", progress=False)
    record = json.loads((tmp_path / "default" / "provenance.json").read_text())
    assert record["parameters"]["measure_config"] == MeasureConfig.for_masks("labels").to_dict()


def test_run_measure_progress_bar_on_stderr(dataset, tmp_path, capsys):
    run_measure(dataset, tmp_path, masks="labels", progress=True)
    assert "measure" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("option", "value"), [("masks", "oracle"), ("fuse", "median"), ("workers", 0)]
)
def test_run_measure_bad_option_raises(dataset, tmp_path, option, value):
    with pytest.raises(ValidationError, match=option):
        run_measure(dataset, tmp_path, progress=False, **{"masks": "labels", option: value})


def test_run_measure_missing_manifest_raises_manifest_error(tmp_path):
    with pytest.raises(ManifestError, match="not found"):
        run_measure(tmp_path / "nope.csv", tmp_path / "out", masks="labels", progress=False)


def test_run_measure_synthetic_dataset_end_to_end(tmp_path, monkeypatch):
    synth = pytest.importorskip("sunkit.synth")
    csv = synth.generate_dataset(tmp_path / "syn", n_plants=2, seed=1, camera="d435", image_scale=0.25, progress=False)
    views, plants = run_measure(csv, tmp_path / "out", masks="labels", progress=False, fuse="max")
    manifest = bh.read_manifest(csv)
    assert list(views["plant_id"]) == list(manifest["plant_id"])
    extras = [c for c in manifest.columns if c not in ("plant_id", "view", "color", "depth", "intrinsics", "labels")]
    assert list(views.columns[-len(extras):]) == extras  # synth's own columns carried through
    assert set(views["status"]) <= {"ok", "failed"} and (views["status"] == "ok").any()
    for _, plant in plants.iterrows():
        sides = [plant["diameter_front_mm"], plant["diameter_side_mm"]]
        if plant["status"] == "ok":
            assert plant["diameter_mm"] == max(sides)
    before = bh.table_bytes(tmp_path / "out")
    monkeypatch.setattr(capture, "_capture_masks", lambda *a, **k: pytest.fail("resume re-measured a capture"))
    run_measure(csv, tmp_path / "out", masks="labels", progress=False, fuse="max", resume=True)
    assert bh.table_bytes(tmp_path / "out") == before


def test_batch_imports_without_torch():
    code = "import sys, sunkit.batch; assert 'torch' not in sys.modules, 'sunkit.batch loaded torch'"
    subprocess.run([sys.executable, "-c", code], check=True)


def test_run_measure_writes_observations_beside_the_tables(clean_run):
    from sunkit.batch.observations import observations_table
    views = pd.read_csv(clean_run / "views.csv", dtype={"plant_id": str})
    plants = pd.read_csv(clean_run / "plants.csv", dtype={"plant_id": str})
    assert (clean_run / "observations.csv").read_text() == format_table(observations_table(views, plants))
