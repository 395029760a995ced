"""The pipelined in-process run: stages overlap, payloads and tables are the serial run's."""

import threading
import time

import pytest
from batch_helpers import dataset, table_bytes  # noqa: F401  (fixture)

from sunkit.batch import run_measure
from sunkit.batch.executors import run_pipelined
from sunkit.errors import ValidationError


def test_run_pipelined_yields_in_task_order_what_the_serial_run_gives():
    tasks = list(range(20))

    def prepare(t):
        time.sleep(0.002 * (t % 3))  # finishing out of order in the pool
        return t * t

    def finish(t, prepared):
        return {"row": t, "value": prepared + 1}

    serial = [finish(t, prepare(t)) for t in tasks]
    assert list(run_pipelined(prepare, finish, tasks, threads=3, ahead=5)) == serial


def test_run_pipelined_prepares_ahead_in_threads_but_bounded():
    started, lock = [], threading.Lock()
    names = set()

    def prepare(t):
        with lock:
            started.append(t)
            names.add(threading.current_thread().name)
        return t

    seen_ahead = []

    def finish(t, prepared):
        time.sleep(0.01)  # a slow measuring stage: the pool runs ahead while it works
        with lock:
            seen_ahead.append(len(started) - t - 1)
        return {"row": t}

    list(run_pipelined(prepare, finish, list(range(12)), threads=2, ahead=3))
    assert max(seen_ahead) <= 3  # never more than `ahead` tasks prepared beyond the one finishing
    assert max(seen_ahead) >= 1  # and it does prepare ahead
    assert all(n.startswith("sunkit-prepare") for n in names)


def test_run_pipelined_rejects_impossible_settings():
    with pytest.raises(ValidationError, match="threads and ahead"):
        list(run_pipelined(lambda t: t, lambda t, p: {}, [1], threads=0))


@pytest.mark.parametrize("threads", [1, 2, 3])
def test_pipelined_run_measure_writes_the_serial_bytes(dataset, tmp_path, threads):  # noqa: F811
    serial = tmp_path / "serial"
    run_measure(dataset, serial, masks="labels", progress=False, threads=0)
    piped = tmp_path / f"piped{threads}"
    run_measure(dataset, piped, masks="labels", progress=False, threads=threads)
    assert table_bytes(piped) == table_bytes(serial)


def test_run_measure_rejects_negative_threads(dataset, tmp_path):  # noqa: F811
    with pytest.raises(ValidationError, match="threads must be an integer >= 0"):
        run_measure(dataset, tmp_path, masks="labels", progress=False, threads=-1)
