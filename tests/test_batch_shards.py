"""Shards: atomic JSON per row, fingerprints, resume planning; a torn or foreign shard is ignored."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from sunkit.batch import read_shards, run_measure
from sunkit.batch.shards import (
    SHARD_DIR,
    SHARD_SCHEMA,
    hash_sources,
    plan_rows,
    prepare_out_dir,
    row_fingerprint,
    to_jsonable,
    write_atomic,
    write_shard,
)

sys.path.insert(0, str(Path(__file__).parent))
import batch_helpers as bh  # noqa: E402
from batch_helpers import clean_run, dataset  # noqa: E402, F401  (fixtures)

_PATHS = ("color", "depth")


def test_run_measure_without_resume_discards_old_shards(dataset, tmp_path):
    run_measure(dataset, tmp_path, masks="labels", progress=False)
    stale = tmp_path / ".shards" / ("0" * 64 + ".json")
    stale.write_text("{}")
    run_measure(dataset, tmp_path, masks="labels", progress=False)
    assert not stale.exists()
    assert len(read_shards(tmp_path)) == 8


def test_run_measure_resume_ignores_a_corrupt_shard(clean_run, dataset, tmp_path):
    run_measure(dataset, tmp_path, masks="labels", progress=False)
    victim = sorted((tmp_path / ".shards").glob("*.json"))[0]
    victim.write_text('{"schema": 1, "finger')  # a torn write (cannot happen with os.replace, but be safe)
    run_measure(dataset, tmp_path, masks="labels", progress=False, resume=True)
    assert bh.table_bytes(tmp_path) == bh.table_bytes(clean_run)
    assert json.loads(victim.read_text())["fingerprint"] == victim.stem


def _payload(fp: str, **extra) -> dict:
    return {"schema": SHARD_SCHEMA, "fingerprint": fp, "row": 1, "plant_id": "p", "view": "front",
            "record": {"status": "ok"}, "traceback": None, **extra}


def test_read_shards_keeps_only_shards_of_this_format(tmp_path):
    shard_dir = tmp_path / SHARD_DIR
    shard_dir.mkdir()
    write_shard(shard_dir, _payload("a" * 64))
    write_shard(shard_dir, _payload("b" * 64, schema=SHARD_SCHEMA + 1))  # another format
    (shard_dir / ("c" * 64 + ".json")).write_text(json.dumps(_payload("d" * 64)))  # name != fingerprint
    assert list(read_shards(tmp_path)) == ["a" * 64]
    assert read_shards(tmp_path / "absent") == {}


def test_write_atomic_replaces_and_leaves_no_temporary_file(tmp_path):
    path = tmp_path / "t.csv"
    write_atomic(path, "old\n")
    write_atomic(path, "new\n")
    assert path.read_text() == "new\n"
    assert [p.name for p in tmp_path.iterdir()] == ["t.csv"]


def test_to_jsonable_gives_plain_json_types(tmp_path):
    value = {1: np.float64(0.5), "a": np.arange(2), "t": (np.int64(3), tmp_path)}
    assert to_jsonable(value) == {"1": 0.5, "a": [0, 1], "t": [3, str(tmp_path)]}
    json.dumps(to_jsonable(value))


def test_row_fingerprint_depends_on_identity_hashes_and_common():
    row = {"plant_id": "p1", "view": "front", "color": "c.png", "depth": "d.png"}
    hashes = {"c.png": "1", "d.png": "2"}
    fp = row_fingerprint(row, hashes, {"masks": "labels"}, path_columns=_PATHS)
    assert fp == row_fingerprint(dict(reversed(row.items())), hashes, {"masks": "labels"}, path_columns=_PATHS)
    assert fp != row_fingerprint({**row, "view": "side"}, hashes, {"masks": "labels"}, path_columns=_PATHS)
    assert fp != row_fingerprint(row, {**hashes, "d.png": "3"}, {"masks": "labels"}, path_columns=_PATHS)
    assert fp != row_fingerprint(row, hashes, {"masks": "model"}, path_columns=_PATHS)
    assert len(fp) == 64


def test_plan_rows_fails_invalid_rows_and_skips_existing_shards():
    manifest = pd.DataFrame({
        "row": [2, 3, 4], "plant_id": ["p1", "p1", "p2"], "view": ["front", "side", "top"],
        "color": ["a", "b", "c"], "depth": ["d", "e", "f"], "row_error": ["", "", "unknown view 'top'"],
    })
    common = {"masks": "labels"}
    done = row_fingerprint(manifest.iloc[0].to_dict(), {}, common, path_columns=_PATHS)

    def failed(plant_id, view, error):
        return {"plant_id": plant_id, "view": view, "status": "failed", "error": error}

    records, fingerprints, tasks = plan_rows(
        manifest, {}, common, {done: {}}, path_columns=_PATHS, failed_record=failed,
        make_task=lambda row, fp: (row["row"], fp),
    )
    assert records[:2] == [None, None]
    assert records[2]["error"] == "ManifestError: unknown view 'top'"
    assert fingerprints[0] == done and fingerprints[1] and fingerprints[2] is None
    assert tasks == [(3, fingerprints[1])]


def test_prepare_out_dir_removes_stale_outputs_unless_resuming(tmp_path):
    shard_dir = prepare_out_dir(tmp_path, resume=False, outputs=("views.csv",))
    (tmp_path / "views.csv").write_text("old")
    (tmp_path / "keep.txt").write_text("mine")
    (shard_dir / "x.json").write_text("{}")
    (shard_dir / ".x.json.1.tmp").write_text("")
    prepare_out_dir(tmp_path, resume=True, outputs=("views.csv",))
    assert not (tmp_path / "views.csv").exists() and (tmp_path / "keep.txt").exists()
    assert [p.name for p in shard_dir.iterdir()] == ["x.json"]
    prepare_out_dir(tmp_path, resume=False, outputs=("views.csv",))
    assert list(shard_dir.iterdir()) == []


def test_hash_sources_changes_with_a_file(tmp_path):
    (tmp_path / "pkg").mkdir()
    (tmp_path / "pkg" / "a.py").write_text("x = 1\n")
    (tmp_path / "b.py").write_text("y = 2\n")
    before = hash_sources(tmp_path, ("pkg", "b.py"))
    assert before == hash_sources(tmp_path, ("pkg", "b.py"))
    (tmp_path / "pkg" / "a.py").write_text("x = 2\n")
    assert hash_sources(tmp_path, ("pkg", "b.py")) != before
