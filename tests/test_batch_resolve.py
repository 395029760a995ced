"""sunkit.batch.rechoose.resolve_indistinct: a close call that the plant's other view settles."""

import json

import pandas as pd
import pytest

import sunkit.batch.rechoose as rechoose
from sunkit.batch.capture import MeasureTask
from sunkit.batch.shards import SHARD_DIR, SHARD_SCHEMA, to_jsonable
from sunkit.measure import MeasureConfig
from sunkit.measure.results import ViewMeasurement
from sunkit.seg.target import INDISTINCT

FAILED = f"MeasurementError: {INDISTINCT}: 2 heads of plausible size, the two most central within 0.3 deg"


def _task(row, fp):
    return MeasureTask(row=int(row["row"]), plant_id=row["plant_id"], view=row["view"], color="c.png",
                       depth="d.png", intrinsics="i.json", labels="", masks="model", weights=None,
                       config=MeasureConfig(), polygons=False, fingerprint=fp)


def _rec(plant, view, d, status="ok", error=None):
    if status != "ok":
        return {"plant_id": plant, "view": view, "status": status, "error": error, "flags": ""}
    record = ViewMeasurement(plant, view, diameter_mm=d, diameter_u_mm=0.5, thickness_mm=30.0 if view == "side"
                             else None, thickness_u_mm=0.5 if view == "side" else None).to_dict()
    return to_jsonable({**record, "status": "ok", "error": None})


@pytest.fixture()
def run(tmp_path, monkeypatch):
    """p1: a side view that failed as indistinct beside a 200 mm front; p2: the same without a measured
    front; p3: a side view that failed for another reason; p4: a front that failed as indistinct beside
    a 150 mm side. ``heads[view]`` are the diameters of the two closest heads (rank 0, rank 1)."""
    records = [_rec("p1", "front", 200.0), _rec("p1", "side", None, "failed", FAILED),
               _rec("p2", "front", None, "failed", "MeasurementError: no disc"), _rec("p2", "side", None, "failed", FAILED),
               _rec("p3", "front", 200.0), _rec("p3", "side", None, "failed", "no disc_edge pixels in the side view"),
               _rec("p4", "front", None, "failed", FAILED), _rec("p4", "side", 150.0)]
    manifest = pd.DataFrame({"row": range(1, 9), "plant_id": [r["plant_id"] for r in records],
                             "view": [r["view"] for r in records]})
    (tmp_path / SHARD_DIR).mkdir()
    calls = []
    heads = {"side": [120.0, 199.0], "front": [151.0, 230.0]}

    def fake_measure(task):
        calls.append(task)
        assert task.close_call
        rec = _rec(task.plant_id, task.view, heads[task.view][int(task.runner_up)])
        rec["flags"] = "target_ambiguous"  # a close call measured: ambiguous by construction
        return {"schema": SHARD_SCHEMA, "fingerprint": task.fingerprint, "row": task.row,
                "plant_id": task.plant_id, "view": task.view, "record": rec, "traceback": None,
                "geometry": {"schema": 1, "view": task.view}}

    monkeypatch.setattr(rechoose, "measure_task", fake_measure)
    return tmp_path, manifest, records, [f"fp{i}" for i in range(8)], calls, heads


def test_the_one_head_that_agrees_with_the_other_view_replaces_the_failure(run):
    out, manifest, records, fps, calls, _ = run
    got = rechoose.resolve_indistinct(out, manifest, records, fps, _task, fuse="front")
    # only the indistinct failures beside a measured view of the other kind, each on both heads
    assert [(t.plant_id, t.view, t.runner_up) for t in calls] == [
        ("p1", "side", False), ("p1", "side", True), ("p4", "front", False), ("p4", "front", True)]
    assert got[1]["status"] == "ok" and got[1]["diameter_mm"] == 199.0 and got[1]["thickness_mm"] == 30.0
    assert got[1]["flags"].split(";") == ["target_ambiguous", rechoose.BY_OTHER_VIEW_FLAG]
    assert got[6]["diameter_mm"] == 151.0 and rechoose.BY_OTHER_VIEW_FLAG in got[6]["flags"]
    assert got[2:6] == records[2:6] and got[0] == records[0] and records[1]["status"] == "failed"
    geometry = json.loads((out / "geometry" / "2.json").read_text())
    assert geometry["record"]["diameter_mm"] == 199.0
    # a resumed run reads the second opinions back instead of measuring them again
    again = rechoose.resolve_indistinct(out, manifest, records, fps, _task, fuse="front")
    assert json.dumps(again) == json.dumps(got) and len(calls) == 4


@pytest.mark.parametrize("side_heads", [[199.0, 201.0], [120.0, 300.0]], ids=["both agree", "neither agrees"])
def test_no_head_or_both_agreeing_leaves_the_failure(run, side_heads):
    out, manifest, records, fps, calls, heads = run
    heads["side"] = side_heads
    got = rechoose.resolve_indistinct(out, manifest, records, fps, _task, fuse="front")
    assert got[1] == records[1] and len(calls) == 4


def test_a_head_that_fails_to_measure_does_not_count(run, monkeypatch):
    out, manifest, records, fps, calls, heads = run
    heads["side"] = [201.0, 199.0]  # both would agree, but rank 0 fails to measure
    orig = rechoose.measure_task

    def failing_first(task):
        payload = orig(task)
        if task.view == "side" and not task.runner_up:
            payload["record"] = _rec(task.plant_id, "side", None, "failed", "no disc_edge pixels")
        return payload

    monkeypatch.setattr(rechoose, "measure_task", failing_first)
    got = rechoose.resolve_indistinct(out, manifest, records, fps, _task, fuse="front")
    assert got[1]["diameter_mm"] == 199.0
