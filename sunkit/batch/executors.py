"""Run a manifest runner's tasks: in this process, or on a local or remote Dask cluster.

The executors know nothing about what a task does: they take the function that runs one task
(module-level, so it pickles to workers) and yield its shard payloads (:mod:`sunkit.batch.shards`)
as they finish. A task needs a ``row`` (manifest row number) and a ``fingerprint`` (its shard name).

``workers > 1`` starts a Dask ``LocalCluster`` of ``workers`` processes with one thread each, started
with ``spawn`` (never ``fork``: a forked Open3D/OpenMP runtime can deadlock), and with
``OMP_NUM_THREADS=1`` so workers do not oversubscribe the cores. ``scheduler="tcp://host:8786"``
connects to an existing Dask cluster instead; its workers must see the input paths and have sunkit
installed. A worker that dies fails the tasks it held with a *transient* payload (no shard is
written for it, so a resumed run tries again); a finished result lost with its worker is computed
again up to :data:`LOST_RETRIES` times.
"""

from __future__ import annotations

import logging
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import Any, Protocol, TypeVar

from sunkit.errors import ValidationError

__all__ = ["LOST_RETRIES", "Task", "run_dask", "run_pipelined", "run_serial", "run_tasks"]

logger = logging.getLogger(__name__)

LOST_RETRIES = 2
"""Resubmissions of a task whose finished result was lost with its worker."""


class Task(Protocol):
    """What the executors need of a task (a frozen dataclass, picklable)."""

    @property
    def row(self) -> int: ...

    @property
    def fingerprint(self) -> str: ...


TaskT = TypeVar("TaskT", bound=Task)


def run_serial(run_task: Callable[[TaskT], dict[str, Any]], tasks: Sequence[TaskT]) -> Iterator[dict[str, Any]]:
    """Run the tasks one after the other in this process.

    Parameters
    ----------
    run_task : callable
        ``task -> shard payload``; must not raise for a bad input.
    tasks : sequence
        The tasks, run in this order.

    Yields
    ------
    dict
        Each task's payload as soon as it is known.
    """
    for task in tasks:
        yield run_task(task)


def run_pipelined(
    prepare: Callable[[TaskT], Any],
    finish: Callable[[TaskT, Any], dict[str, Any]],
    tasks: Sequence[TaskT],
    *,
    threads: int = 2,
    ahead: int = 4,
) -> Iterator[dict[str, Any]]:
    """Run the tasks as a two-stage pipeline in this process: ``prepare`` of the next tasks in a pool
    of threads while ``finish`` of the current one runs in this thread.

    The stages overlap on several cores because what ``prepare`` spends its time on releases the
    GIL (image decoding, the model's forward under ONNX Runtime or torch). Each task's two stages
    are the same calls as ``finish(task, prepare(task))`` one after the other, so the payloads are
    the serial run's, yielded in task order; at most ``ahead`` prepared tasks wait (memory does not
    grow with the number of tasks).

    Parameters
    ----------
    prepare : callable
        ``task -> prepared``; must not raise for a bad input (return the failure as data).
    finish : callable
        ``(task, prepared) -> shard payload``; must not raise for a bad input.
    tasks : sequence
        The tasks, in order.
    threads : int, keyword-only
        Threads of the ``prepare`` pool (>= 1).
    ahead : int, keyword-only
        Tasks prepared ahead of the one being finished (>= 1).

    Yields
    ------
    dict
        Each task's payload, in task order.
    """
    if threads < 1 or ahead < 1:
        raise ValidationError(f"threads and ahead must be >= 1, got {threads} and {ahead}")
    it = iter(tasks)
    with ThreadPoolExecutor(max_workers=threads, thread_name_prefix="sunkit-prepare") as pool:
        pending: deque = deque()
        for task in it:
            pending.append((task, pool.submit(prepare, task)))
            if len(pending) >= ahead:
                break
        while pending:
            task, fut = pending.popleft()
            nxt = next(it, None)
            if nxt is not None:
                pending.append((nxt, pool.submit(prepare, nxt)))
            yield finish(task, fut.result())


def run_dask(
    run_task: Callable[[TaskT], dict[str, Any]],
    tasks: Sequence[TaskT],
    *,
    workers: int,
    scheduler: str | None,
    failed_record: Callable[[TaskT, str], dict[str, Any]],
    name: str,
) -> Iterator[dict[str, Any]]:
    """Run the tasks on Dask workers; yield payloads in order of completion.

    Parameters
    ----------
    run_task : callable
        ``task -> shard payload``, a module-level function (it is pickled to the workers); must not
        raise for a bad input.
    tasks : sequence
        The tasks.
    workers : int, keyword-only
        Processes of the local cluster (ignored with ``scheduler``).
    scheduler : str or None, keyword-only
        Address of an existing Dask scheduler (``tcp://host:8786``).
    failed_record : callable, keyword-only
        ``(task, error) -> record`` for a task whose worker died.
    name : str, keyword-only
        Prefix of the Dask task keys (``{name}-{row}-{fingerprint[:12]}``).

    Yields
    ------
    dict
        Each task's payload; for a task lost with its worker ``{"transient": True, "row",
        "fingerprint", "record"}`` whose record says ``worker failure (...); run again with --resume``.

    Raises
    ------
    ValidationError
        The scheduler cannot be reached.
    """
    import dask  # heavy, and only for parallel runs
    from distributed import Client, LocalCluster, as_completed

    cluster = None
    with dask.config.set({"distributed.worker.multiprocessing-method": "spawn"}):
        if scheduler:
            try:
                client = Client(scheduler, timeout="20s")
            except (OSError, TimeoutError) as exc:
                raise ValidationError(f"cannot connect to the Dask scheduler {scheduler!r}: {exc}") from None
        else:
            threads_env = {k: "1" for k in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")}
            cluster = LocalCluster(
                n_workers=workers,
                threads_per_worker=1,
                processes=True,
                dashboard_address="127.0.0.1:0",  # a free port: no clash (and no warning) with a running cluster
                env=threads_env,
            )
            client = Client(cluster)
    try:
        by_key: dict[str, tuple[TaskT, int]] = {}  # future key -> (task, attempt)

        def submit(task: TaskT, attempt: int) -> Any:
            key = f"{name}-{task.row}-{task.fingerprint[:12]}" + (f"-retry{attempt}" if attempt else "")
            fut = client.submit(run_task, task, pure=False, key=key)
            by_key[fut.key] = (task, attempt)
            return fut

        pending = as_completed([submit(task, 0) for task in tasks])
        for fut in pending:
            task, attempt = by_key.pop(fut.key)
            if fut.status == "finished":
                yield fut.result()
            elif fut.status != "error" and attempt < LOST_RETRIES:
                # a finished result held by a worker that died before we fetched it: compute it again
                logger.info("row %d: task %s, resubmitting", task.row, fut.status)
                pending.add(submit(task, attempt + 1))
            else:  # the task's worker died (KilledWorker) or it was lost again: report, keep no shard
                reason = f"task {fut.status}"
                if fut.status == "error":
                    exc = fut.exception()
                    reason = f"{type(exc).__name__}: {exc}"
                yield {
                    "transient": True,
                    "row": task.row,
                    "fingerprint": task.fingerprint,
                    "record": failed_record(task, f"worker failure ({reason}); run again with --resume"),
                }
            fut.release()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def run_tasks(
    run_task: Callable[[TaskT], dict[str, Any]],
    tasks: Sequence[TaskT],
    *,
    workers: int,
    scheduler: str | None,
    failed_record: Callable[[TaskT, str], dict[str, Any]],
    name: str,
) -> Iterator[dict[str, Any]]:
    """Run the tasks serially (``workers == 1``, no scheduler) or on Dask (see :func:`run_dask`).

    Parameters
    ----------
    run_task, tasks, workers, scheduler, failed_record, name
        As for :func:`run_dask`.

    Returns
    -------
    iterator of dict
        The tasks' payloads (nothing when there is no task: no cluster is started).
    """
    if not tasks:
        return iter(())
    if scheduler or workers > 1:
        return run_dask(
            run_task, tasks, workers=workers, scheduler=scheduler, failed_record=failed_record, name=name
        )
    return run_serial(run_task, tasks)
