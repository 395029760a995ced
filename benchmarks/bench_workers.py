"""Throughput of ``sunkit measure`` with 1 and 2 workers, side by side in one run.

    .venv/bin/python benchmarks/bench_workers.py --plants 12 --camera d435

What is measured, on one synthetic dataset (``sunkit.synth.generate_dataset``, written once):

1. ``workers=1``: the serial runner (this process);
2. ``workers=2``: a Dask ``LocalCluster`` of 2 spawn-started processes, started by ``run_measure``
   (cold: the cluster's start-up, including the workers importing sunkit, numpy, scipy and open3d,
   is inside the wall time);
3. ``scheduler=ADDRESS`` of an already started and warmed-up 2-worker cluster: the steady-state
   throughput a long campaign sees (its start-up is printed beside it);
4. the serial fraction: the time of the serial run spent outside ``measure_capture`` (manifest, SHA-256
   hashing of every input, shard writes with fsync, tables, provenance), which the workers cannot
   share out.

The tables of all runs are compared byte for byte (they must be identical). Expected scaling beyond
2 workers is Amdahl's law with the measured serial fraction ``s`` and the core count ``C``:
``speedup(N) ~ 1 / (s + (1 - s) / min(N, C))``, less the start-up; it is printed for 4, 8 and 16
workers. Timings on a shared machine are noisy: the load average is printed beside them.

Reading the numbers
-------------------
- A worker is a process: the parallel rate can only exceed the serial one by the CPU the machine
  has free. With a load average above the core count (other jobs using every core) two workers
  measure at about the serial rate; the speedup appears on idle cores.
- The cold ``--workers N`` run pays the cluster start-up (spawned processes import numpy, scipy,
  pandas, OpenCV and Open3D: several seconds each). It pays off once
  ``captures * t_capture * (1 - 1/N)`` exceeds it, i.e. for a few hundred captures and up; for a
  few dozen, ``--workers 1`` is faster. A long campaign should keep a cluster running and pass
  ``--scheduler``.
- The calling process hashes every input, writes each shard (with fsync) and builds the tables; that
  share ``s`` (a few ms per capture plus a fixed part for the manifest and provenance) bounds the
  speedup at ``1/s`` however many workers run; beyond that the scheduler (about 1 ms per task) and
  the disk holding the captures are the next limits.
"""

from __future__ import annotations

import argparse
import os
import shutil
import tempfile
import time
from pathlib import Path


def _local_cluster(workers: int):
    """A LocalCluster configured as ``run_measure`` configures its own (spawn, 1 thread, 1 OpenMP thread)."""
    import dask
    from distributed import LocalCluster

    with dask.config.set({"distributed.worker.multiprocessing-method": "spawn"}):
        return LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            dashboard_address="127.0.0.1:0",
            env={"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"},
        )


def _warm(cluster) -> float:
    """Import the measurement stack on every worker; returns the seconds it took."""
    from distributed import Client

    t0 = time.perf_counter()
    with Client(cluster) as client:
        client.run(lambda: [__import__(m) for m in ("sunkit.batch", "sunkit.io", "sunkit.measure", "open3d")] and None)
    return time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--plants", type=int, default=12, help="plants (2 captures each)")
    parser.add_argument("--camera", default="d435", help="synth camera preset (d435 = 640x480)")
    parser.add_argument("--image-scale", type=float, default=1.0, help="synth image scale")
    parser.add_argument("--data", type=Path, default=None, help="use this samples.csv instead of synth")
    parser.add_argument("--workers", type=int, nargs="+", default=[2], help="parallel worker counts")
    parser.add_argument("--keep", action="store_true", help="keep the temporary folder")
    args = parser.parse_args()

    import sunkit.batch as batch
    import sunkit.batch.capture as capture
    import sunkit.measure  # noqa: F401 - import open3d/scipy now, not inside the timed serial run

    tmp = Path(tempfile.mkdtemp(prefix="bench_workers_"))
    try:
        if args.data is None:
            from sunkit.synth import generate_dataset

            t0 = time.perf_counter()
            csv = generate_dataset(
                tmp / "data", n_plants=args.plants, seed=0, camera=args.camera, image_scale=args.image_scale,
                progress=False,
            )
            print(f"dataset: {args.plants} plants, camera {args.camera}, written in {time.perf_counter() - t0:.1f} s")
        else:
            csv = args.data
        with open(csv) as fh:
            n_captures = sum(1 for _ in fh) - 1

        inside = [0.0]  # seconds spent in measure_capture during the serial run
        real = capture.measure_capture

        def timed(*a, **k):
            t = time.perf_counter()
            try:
                return real(*a, **k)
            finally:
                inside[0] += time.perf_counter() - t

        rows = []  # (label, workers, wall_s, start-up_s)
        outputs = {}

        code = set()  # the measuring code's hash before and after each run: edits would explain a diff

        def run(label: str, workers: int, **kwargs) -> float:
            out = tmp / f"out_{len(outputs)}"
            code.add(batch.code_fingerprint())
            t0 = time.perf_counter()
            views, _ = batch.run_measure(csv, out, masks="labels", progress=False, workers=workers, **kwargs)
            wall = time.perf_counter() - t0
            code.add(batch.code_fingerprint())
            outputs[label] = ((out / "views.csv").read_bytes(), (out / "plants.csv").read_bytes())
            failed = int((views["status"] != "ok").sum())
            print(f"{label}: {wall:.2f} s wall ({failed} rows failed)", flush=True)
            return wall

        capture.measure_capture = timed  # measure_task looks it up in its module at call time
        try:
            base = run("serial", 1)
        finally:
            capture.measure_capture = real
        rows.append(("serial (--workers 1)", 1, base, 0.0))
        for workers in [w for w in args.workers if w > 1]:
            wall = run(f"--workers {workers}", workers)
            rows.append((f"--workers {workers} (cold: cluster start-up inside)", workers, wall, float("nan")))
            t0 = time.perf_counter()
            with _local_cluster(workers) as cluster:
                startup = time.perf_counter() - t0 + _warm(cluster)
                wall = run(f"--scheduler, {workers} warm workers", workers, scheduler=cluster.scheduler_address)
            rows.append((f"--scheduler ADDR ({workers} warm workers)", workers, wall, startup))

        identical = len(set(outputs.values())) == 1
        cores = os.cpu_count() or 1
        load = os.getloadavg()
        print()
        print(f"{n_captures} captures; machine: {cores} cores, load average "
              f"{load[0]:.1f} / {load[1]:.1f} / {load[2]:.1f} (1/5/15 min)")
        print(f"tables byte-identical across all runs: {identical}")
        if len(code) > 1:
            print("WARNING: sunkit's measuring code changed while the benchmark ran; rerun it")
        print()
        print("| run | workers | wall s | captures/s | speedup vs serial | cluster start-up + warm-up s |")
        print("| --- | --- | --- | --- | --- | --- |")
        for label, workers, wall, startup in rows:
            st = "-" if startup != startup else f"{startup:.2f}"  # NaN: inside the wall time
            print(f"| {label} | {workers} | {wall:.2f} | {n_captures / wall:.2f} | {base / wall:.2f} | {st} |")

        serial = max(base - inside[0], 0.0)
        s = serial / base
        print()
        print(
            f"serial run: {inside[0]:.2f} s of {base:.2f} s inside measure_capture "
            f"({inside[0] / n_captures * 1000:.0f} ms per capture); outside it (manifest, hashing, shards, "
            f"tables, provenance): {serial:.2f} s, serial fraction s = {s:.3f}"
        )
        print("expected steady-state speedup with N warm workers (Amdahl, s as measured):")
        for n in (2, 4, 8, 16):
            print(f"  {n:2d} workers: {1 / (s + (1 - s) / min(n, cores)):.2f}x on this {cores}-core machine, "
                  f"{1 / (s + (1 - s) / n):.2f}x with >= {n} free cores")
    finally:
        if args.keep:
            print(f"kept {tmp}")
        else:
            shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
