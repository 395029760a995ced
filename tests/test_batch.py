"""The batch runner: contract tables, determinism, resume (also after kill -9), parallel == serial."""

from __future__ import annotations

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

import sunkit.batch as batch
from sunkit.batch import PLANT_COLUMNS, VIEW_COLUMNS, read_shards, run_measure
from sunkit.errors import ManifestError, ValidationError
from sunkit.provenance import hash_file

sys.path.insert(0, str(Path(__file__).parent))
import batch_helpers as bh  # noqa: E402


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> Path:
    return bh.write_dataset(tmp_path_factory.mktemp("data"))


@pytest.fixture(scope="module")
def clean_run(dataset, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("clean")
    run_measure(dataset, out, progress=False)
    return out


def _bytes(out: Path) -> tuple[bytes, bytes]:
    return (out / "views.csv").read_bytes(), (out / "plants.csv").read_bytes()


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
    views, plants = run_measure(dataset, tmp_path, progress=False)
    assert (tmp_path / "views.csv").read_text() == batch.format_table(views)
    assert (tmp_path / "plants.csv").read_text() == batch.format_table(plants)


def test_run_measure_rerun_is_byte_identical(clean_run, dataset, tmp_path):
    run_measure(dataset, tmp_path, progress=False)
    assert _bytes(tmp_path) == _bytes(clean_run)


def test_run_measure_resume_measures_nothing_when_finished(clean_run, dataset, tmp_path, monkeypatch):
    run_measure(dataset, tmp_path, progress=False)
    calls = []
    real = batch.measure_capture
    monkeypatch.setattr(batch, "measure_capture", lambda *a, **k: calls.append(a) or real(*a, **k))
    run_measure(dataset, tmp_path, progress=False, resume=True)
    assert calls == []
    assert _bytes(tmp_path) == _bytes(clean_run)


def test_run_measure_resume_remeasures_a_changed_capture(dataset, tmp_path, monkeypatch):
    data = tmp_path / "data"
    csv = bh.write_dataset(data)
    out = tmp_path / "out"
    run_measure(csv, out, progress=False)
    capture, masks = bh.render_front(110.0, 500.0)  # p2's front view replaced by another disc
    bh.write_capture(capture, data / "p2_front_color.png", data / "p2_front_depth.png", data / "p2_front.json")
    bh.write_labels(data / "p2_front.txt", bh.labels_from_masks(masks))
    calls = []
    real = batch.measure_capture
    monkeypatch.setattr(batch, "measure_capture", lambda *a, **k: calls.append(k["plant_id"]) or real(*a, **k))
    run_measure(csv, out, progress=False, resume=True)
    assert calls == ["p2"]
    fresh = tmp_path / "fresh"
    run_measure(csv, fresh, progress=False)
    assert _bytes(out) == _bytes(fresh)


def test_run_measure_without_resume_discards_old_shards(dataset, tmp_path):
    run_measure(dataset, tmp_path, progress=False)
    stale = tmp_path / ".shards" / ("0" * 64 + ".json")
    stale.write_text("{}")
    run_measure(dataset, tmp_path, progress=False)
    assert not stale.exists()
    assert len(read_shards(tmp_path)) == 8


def test_run_measure_resume_ignores_a_corrupt_shard(clean_run, dataset, tmp_path):
    run_measure(dataset, tmp_path, progress=False)
    victim = sorted((tmp_path / ".shards").glob("*.json"))[0]
    victim.write_text('{"schema": 1, "finger')  # a torn write (cannot happen with os.replace, but be safe)
    run_measure(dataset, tmp_path, progress=False, resume=True)
    assert _bytes(tmp_path) == _bytes(clean_run)
    assert json.loads(victim.read_text())["fingerprint"] == victim.stem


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
    run_measure(sys.argv[1], sys.argv[2], progress=False)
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
    run_measure(dataset, out, progress=False, resume=True)
    assert _bytes(out) == _bytes(clean_run)
    provenance = json.loads((out / "provenance.json").read_text())
    assert provenance["extra"]["n_reused"] == done


def test_run_measure_two_workers_equal_serial(clean_run, dataset, tmp_path):
    run_measure(dataset, tmp_path, progress=False, workers=2)
    assert _bytes(tmp_path) == _bytes(clean_run)


def test_run_measure_scheduler_address_equals_serial(clean_run, dataset, tmp_path):
    from distributed import LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address="127.0.0.1:0") as cluster:
        run_measure(dataset, tmp_path, progress=False, scheduler=cluster.scheduler_address)
    assert _bytes(tmp_path) == _bytes(clean_run)


_CRASH_PRELOAD = textwrap.dedent(
    """
    import os
    import sunkit.measure as m
    if not hasattr(m, "_real_measure_view"):  # dask may run a preload twice in one process
        m._real_measure_view = m.measure_view
    def crash(capture, masks, **kwargs):
        if capture.plant_id == "p2" and kwargs["view"] == "front":
            os._exit(13)  # the worker process dies (a segfault in a native library looks the same)
        return m._real_measure_view(capture, masks, **kwargs)
    m.measure_view = crash
    """
)


def test_run_measure_worker_death_fails_row_and_resume_retries(clean_run, dataset, tmp_path):
    import dask
    from distributed import LocalCluster

    preload = tmp_path / "crash_preload.py"
    preload.write_text(_CRASH_PRELOAD)
    out = tmp_path / "out"
    with dask.config.set({"distributed.scheduler.allowed-failures": 0}):
        with LocalCluster(
            n_workers=1, threads_per_worker=1, processes=True, dashboard_address="127.0.0.1:0", preload=[str(preload)]
        ) as cluster:
            views, _ = run_measure(dataset, out, progress=False, scheduler=cluster.scheduler_address)
    lost = views["error"].fillna("").str.startswith("worker failure (KilledWorker")
    bad = views[(views["plant_id"] == "p2") & (views["view"] == "front")].iloc[0]
    assert bad["status"] == "failed" and lost[bad.name]
    assert lost.sum() <= 2  # tasks queued on the dying worker may be lost with it; each says so
    clean = (clean_run / "views.csv").read_text().splitlines()
    got = (out / "views.csv").read_text().splitlines()
    assert [g for g, is_lost in zip(got[1:], lost, strict=True) if not is_lost] == [
        c for c, is_lost in zip(clean[1:], lost, strict=True) if not is_lost
    ]
    assert len(read_shards(out)) == 8 - lost.sum()  # no shard for a lost capture ...
    run_measure(dataset, out, progress=False, resume=True)  # ... so resume measures it
    assert _bytes(out) == _bytes(clean_run)


def test_run_measure_unexpected_error_fails_only_its_row(clean_run, dataset, tmp_path, monkeypatch):
    import sunkit.measure

    real = sunkit.measure.measure_view

    def buggy(capture, masks, **kwargs):
        if capture.plant_id == "p3" and kwargs["view"] == "side":
            raise TypeError("a bug")
        return real(capture, masks, **kwargs)

    monkeypatch.setattr(sunkit.measure, "measure_view", buggy)
    views, _ = run_measure(dataset, tmp_path, progress=False)
    bad = views[(views["plant_id"] == "p3") & (views["view"] == "side")].iloc[0]
    assert bad["status"] == "failed"
    assert bad["error"] == "unexpected TypeError: a bug"
    shard = next(s for s in read_shards(tmp_path).values() if s["plant_id"] == "p3" and s["view"] == "side")
    assert "TypeError: a bug" in shard["traceback"]
    clean = (clean_run / "views.csv").read_text().splitlines()
    got = (tmp_path / "views.csv").read_text().splitlines()
    assert [line for i, line in enumerate(got) if i != 6] == [line for i, line in enumerate(clean) if i != 6]


class _ColourPredictor:
    """Stands in for the segmentation model: the analytic scenes paint each class its own colour."""

    loads: list = []

    def __init__(self, weights):
        self.loads.append(weights)

    def predict(self, color):
        import types

        import numpy as np

        disc = np.all(color == (110, 70, 20), axis=-1)
        band = np.all(color == (150, 140, 60), axis=-1)
        return types.SimpleNamespace(masks=np.stack([disc, band]))


def test_run_measure_model_masks_load_once_and_hash_weights(dataset, tmp_path, monkeypatch):
    predict = pytest.importorskip("sunkit.seg.predict")
    monkeypatch.setattr(predict, "load_predictor", _ColourPredictor)
    monkeypatch.setattr(_ColourPredictor, "loads", [])
    monkeypatch.setattr(batch, "_PREDICTORS", {})
    weights = tmp_path / "model.pt"
    weights.write_bytes(b"not really weights")
    out = tmp_path / "out"
    views, plants = run_measure(dataset, out, progress=False, masks="model", weights=weights)
    assert _ColourPredictor.loads == [str(weights)]  # once per process, not once per capture
    assert (views["status"] == "ok").all(), views["error"].tolist()
    assert (plants["status"] == "ok").all()
    record = json.loads((out / "provenance.json").read_text())
    assert record["weights"] == {"path": str(weights), "sha256": hash_file(weights)}
    assert record["parameters"]["masks"] == "model"
    calls = []
    real = batch.measure_capture
    monkeypatch.setattr(batch, "measure_capture", lambda *a, **k: calls.append(1) or real(*a, **k))
    weights.write_bytes(b"retrained weights")  # other weights: nothing can be reused on resume
    run_measure(dataset, out, progress=False, masks="model", weights=weights, resume=True)
    assert len(calls) == 8


def test_run_measure_model_missing_weights_raises(dataset, tmp_path):
    from sunkit.errors import DataFileError

    with pytest.raises(DataFileError, match="model weights not found"):
        run_measure(dataset, tmp_path, progress=False, masks="model", weights=tmp_path / "absent.pt")


def test_run_measure_writes_provenance(dataset, tmp_path):
    run_measure(dataset, tmp_path, progress=False, fuse="max", command=["sunkit", "measure", "x"])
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


def test_run_measure_progress_bar_on_stderr(dataset, tmp_path, capsys):
    run_measure(dataset, tmp_path, progress=True)
    assert "measure" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("option", "value"), [("masks", "oracle"), ("fuse", "median"), ("workers", 0)]
)
def test_run_measure_bad_option_raises(dataset, tmp_path, option, value):
    with pytest.raises(ValidationError, match=option):
        run_measure(dataset, tmp_path, progress=False, **{option: value})


def test_run_measure_missing_manifest_raises_manifest_error(tmp_path):
    with pytest.raises(ManifestError, match="not found"):
        run_measure(tmp_path / "nope.csv", tmp_path / "out", progress=False)


def test_format_table_is_deterministic_text():
    import numpy as np

    df = pd.DataFrame(
        {
            "x_mm": [-0.0, 1 / 3, np.nan, None],
            "n": pd.array([1, None, 3, 4], dtype="Int64"),
            "ok": [True, False, None, "x"],
            "list": [[1, 2], (0.5,), "", None],
        }
    )
    assert batch.format_table(df) == "x_mm,n,ok,list\n0,1,true,1;2\n0.3333333333,,false,0.5\n,3,,\n,4,x,\n"


def test_run_measure_synthetic_dataset_end_to_end(tmp_path, monkeypatch):
    synth = pytest.importorskip("sunkit.synth")
    csv = synth.generate_dataset(tmp_path / "syn", n_plants=2, seed=1, camera="d435", image_scale=0.25, progress=False)
    views, plants = run_measure(csv, tmp_path / "out", progress=False, fuse="max")
    manifest = bh.read_manifest(csv)
    assert list(views["plant_id"]) == list(manifest["plant_id"])
    extras = [c for c in manifest.columns if c not in ("plant_id", "view", "color", "depth", "intrinsics", "labels")]
    assert list(views.columns[-len(extras):]) == extras  # synth's own columns carried through
    assert set(views["status"]) <= {"ok", "failed"} and (views["status"] == "ok").any()
    for _, plant in plants.iterrows():
        sides = [plant["diameter_front_mm"], plant["diameter_side_mm"]]
        if plant["status"] == "ok":
            assert plant["diameter_mm"] == max(sides)
    before = _bytes(tmp_path / "out")
    monkeypatch.setattr(batch, "measure_capture", lambda *a, **k: pytest.fail("resume re-measured a capture"))
    run_measure(csv, tmp_path / "out", progress=False, fuse="max", resume=True)
    assert _bytes(tmp_path / "out") == before
