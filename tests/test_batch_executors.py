"""The executors: parallel and remote runs give the serial bytes; a dead worker fails only its rows."""

from __future__ import annotations

import dataclasses
import sys
import textwrap
from pathlib import Path

from sunkit.batch import read_shards, run_measure
from sunkit.batch.executors import run_serial, run_tasks

sys.path.insert(0, str(Path(__file__).parent))
import batch_helpers as bh  # noqa: E402
from batch_helpers import clean_run, dataset  # noqa: E402, F401  (fixtures)


@dataclasses.dataclass(frozen=True)
class _Task:
    row: int
    fingerprint: str


def _echo(task: _Task) -> dict:
    return {"row": task.row, "fingerprint": task.fingerprint, "record": {"status": "ok"}}


def _never(task: _Task, error: str) -> dict:
    raise AssertionError("no task is lost in this test")


def test_run_serial_yields_in_task_order():
    tasks = [_Task(3, "c"), _Task(1, "a"), _Task(2, "b")]
    assert [p["row"] for p in run_serial(_echo, tasks)] == [3, 1, 2]


def test_run_tasks_without_tasks_starts_nothing():
    # no cluster is started for nothing (workers > 1 would start one)
    assert list(run_tasks(_echo, [], workers=4, scheduler=None, failed_record=_never, name="t")) == []


def test_run_measure_two_workers_equal_serial(clean_run, dataset, tmp_path):
    run_measure(dataset, tmp_path, masks="labels", progress=False, workers=2)
    assert bh.table_bytes(tmp_path) == bh.table_bytes(clean_run)


def test_run_measure_scheduler_address_equals_serial(clean_run, dataset, tmp_path):
    from distributed import LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address="127.0.0.1:0") as cluster:
        run_measure(dataset, tmp_path, masks="labels", progress=False, scheduler=cluster.scheduler_address)
    assert bh.table_bytes(tmp_path) == bh.table_bytes(clean_run)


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
            views, _ = run_measure(dataset, out, masks="labels", progress=False, scheduler=cluster.scheduler_address)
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
    run_measure(dataset, out, masks="labels", progress=False, resume=True)  # ... so resume measures it
    assert bh.table_bytes(out) == bh.table_bytes(clean_run)
