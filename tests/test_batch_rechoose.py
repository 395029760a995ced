"""sunkit.batch.rechoose: the runner-up of an ambiguous front view that disagrees with its side view."""

import json

import pandas as pd
import pytest

import sunkit.batch.rechoose as rechoose
from sunkit.batch.capture import MeasureTask
from sunkit.batch.shards import SHARD_DIR, SHARD_SCHEMA, to_jsonable
from sunkit.measure import MeasureConfig
from sunkit.measure.results import ViewMeasurement


def _rec(plant, view, d, flags="", status="ok"):
    record = ViewMeasurement(plant, view, diameter_mm=d, diameter_u_mm=0.5, flags=flags).to_dict()
    return to_jsonable({**record, "status": status, "error": None})  # as the shards hold it


def _task(row, fp):
    return MeasureTask(row=int(row["row"]), plant_id=row["plant_id"], view=row["view"], color="c.png",
                       depth="d.png", intrinsics="i.json", labels="", masks="model", weights=None,
                       config=MeasureConfig(), polygons=False, fingerprint=fp)


def _stage(tmp_path, monkeypatch, records, runner_up_mm):
    """A run folder, the manifest of ``records`` and a stand-in measurement: every runner-up measures
    ``runner_up_mm[0]`` in its own view. Returns the manifest, the fingerprints and the tasks measured."""
    manifest = pd.DataFrame({"row": range(1, len(records) + 1), "plant_id": [r["plant_id"] for r in records],
                             "view": [r["view"] for r in records]})
    (tmp_path / SHARD_DIR).mkdir()
    calls = []

    def fake_measure(task):
        calls.append(task)
        assert task.runner_up
        rec = _rec(task.plant_id, task.view, runner_up_mm[0])  # the runner-up's own choice: no close call
        return {"schema": SHARD_SCHEMA, "fingerprint": task.fingerprint, "row": task.row,
                "plant_id": task.plant_id, "view": task.view, "record": rec, "traceback": None,
                "geometry": {"schema": 1, "view": task.view}}

    monkeypatch.setattr(rechoose, "measure_task", fake_measure)
    return manifest, [f"fp{i}" for i in range(len(records))], calls


@pytest.fixture()
def run(tmp_path, monkeypatch):
    """Three plants: an ambiguous front far from its side (p1), the same not ambiguous (p2), and an
    ambiguous front that agrees with its side (p3); the runner-up of every front measures 200 mm."""
    records = [_rec("p1", "front", 120.0, "target_ambiguous"), _rec("p1", "side", 198.0),
               _rec("p2", "front", 120.0), _rec("p2", "side", 198.0),
               _rec("p3", "front", 201.0, "target_ambiguous"), _rec("p3", "side", 198.0)]
    runner_up_mm = [200.0]
    manifest, fps, calls = _stage(tmp_path, monkeypatch, records, runner_up_mm)
    return tmp_path, manifest, records, fps, calls, runner_up_mm


def test_a_runner_up_that_agrees_with_the_side_replaces_the_ambiguous_front(run):
    out, manifest, records, fps, calls, _ = run
    got = rechoose.rechoose_ambiguous(out, manifest, records, fps, _task, fuse="front")
    assert [t.plant_id for t in calls] == ["p1"]  # only the ambiguous front that disagrees
    assert got[0]["diameter_mm"] == 200.0
    assert got[0]["flags"].split(";") == ["target_ambiguous", rechoose.RECHOSEN_FLAG]
    assert got[1:] == records[1:] and records[0]["diameter_mm"] == 120.0  # the input is not changed
    geometry = json.loads((out / "geometry" / "1.json").read_text())
    assert geometry["record"]["diameter_mm"] == 200.0 and geometry["row"] == 1
    # a resumed run reads the second measurement back instead of measuring it again
    again = rechoose.rechoose_ambiguous(out, manifest, records, fps, _task, fuse="front")
    assert json.dumps(again) == json.dumps(got) and len(calls) == 1


def test_a_runner_up_that_disagrees_too_leaves_the_first_choice(run):
    out, manifest, records, fps, calls, runner_up_mm = run
    runner_up_mm[0] = 80.0
    got = rechoose.rechoose_ambiguous(out, manifest, records, fps, _task, fuse="front")
    assert len(calls) == 1 and got == records
    assert not (out / "geometry").exists()


def test_the_side_step_measures_an_ambiguous_side_that_disagrees_with_the_front(tmp_path, monkeypatch):
    records = [_rec("p1", "front", 200.0), _rec("p1", "side", 120.0, "target_ambiguous"),
               _rec("p2", "front", 200.0), _rec("p2", "side", 120.0),  # disagrees, but no close call
               _rec("p3", "front", 120.0, "target_ambiguous"), _rec("p3", "side", 199.0, "target_ambiguous")]
    manifest, fps, calls = _stage(tmp_path, monkeypatch, records, [199.0])
    got = rechoose.rechoose_ambiguous(tmp_path, manifest, records, fps, _task, fuse="front", view="side")
    # p3's side disagrees with its front too, but only sides are measured again: p1's and p3's
    assert [(t.plant_id, t.view, t.runner_up) for t in calls] == [("p1", "side", True), ("p3", "side", True)]
    assert got[1]["diameter_mm"] == 199.0 and got[1]["flags"].split(";") == ["target_ambiguous", rechoose.RECHOSEN_FLAG]
    assert got[5] == records[5]  # its runner-up (199 mm) disagrees with the 120 mm front as well
    assert got[2:5] == records[2:5] and got[0] == records[0]
