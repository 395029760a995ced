"""Throughput of the synthetic generator (captures per second), with its stages side by side.

    .venv/bin/python benchmarks/bench_synth.py --plants 10 --camera d435

Part 1 runs ``sunkit.synth.generate_dataset`` end to end on ``--plants`` plants (two captures each)
into a temporary folder and prints captures/s by wall clock and per CPU-second of this process.
Part 2 renders the same plants again plant by plant, timing each stage in the same run: scene
(head sampling, meshes, poses, RaycastingScene), render (ray casting, shadows, shading, colour
sensor), sensor (depth-noise model), write_png (colour + depth PNGs + intrinsics), labels (polygon
extraction + YOLO-seg file). Part 3 (``--workers 2``) repeats part 1 with worker processes.
The machine is shared: the load average is printed beside each timing.
"""

from __future__ import annotations

import argparse
import os
import shutil
import tempfile
import time
from pathlib import Path


def _run(n_plants: int, seed: int, camera: str, workers: int) -> tuple[float, float]:
    from sunkit.synth import generate_dataset

    out = Path(tempfile.mkdtemp(prefix="bench_synth_"))
    t0, c0 = time.perf_counter(), time.process_time()
    generate_dataset(out, n_plants=n_plants, seed=seed, camera=camera, progress=False, workers=workers)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    shutil.rmtree(out, ignore_errors=True)
    return wall, cpu


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--plants", type=int, default=10)
    ap.add_argument("--camera", default="d435")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--workers", type=int, default=1, help="also time generate_dataset with this many processes")
    args = ap.parse_args()

    from sunkit.synth.writer import _write_plant

    n = 2 * args.plants
    _run(1, 999, args.camera, 1)  # warm-up: imports, caches
    load = os.getloadavg()[0]
    wall, cpu = _run(args.plants, args.seed, args.camera, 1)
    print(f"camera={args.camera} plants={args.plants} captures={n} cpus={os.cpu_count()}")
    print(f"[1] generate_dataset, 1 process:  {n / wall:6.2f} captures/s wall ({wall / n * 1000:5.0f} ms/capture), "
          f"{n / cpu:6.2f} captures per CPU-second, load avg {load:.1f}")

    timings: dict[str, float] = {}
    out = Path(tempfile.mkdtemp(prefix="bench_synth_"))
    (out / "captures").mkdir()
    load = os.getloadavg()[0]
    t0 = time.perf_counter()
    for i in range(args.plants):
        _write_plant(out, args.seed, i, args.camera, "default", 1.0, None, timings)
    total = time.perf_counter() - t0
    shutil.rmtree(out, ignore_errors=True)
    print(f"[2] stages (same plants, one process, load avg {load:.1f}): {n / total:6.2f} captures/s wall")
    for k in ("scene", "render", "sensor", "write_png", "labels"):
        t = timings.get(k, 0.0)
        print(f"      {k:10s} {t / n * 1000:7.1f} ms/capture  {100 * t / total:5.1f} %")
    other = total - sum(timings.values())
    print(f"      {'other':10s} {other / n * 1000:7.1f} ms/capture  {100 * other / total:5.1f} %")

    if args.workers > 1:
        load = os.getloadavg()[0]
        wall_w, _ = _run(args.plants, args.seed, args.camera, args.workers)
        print(f"[3] generate_dataset, {args.workers} processes: {n / wall_w:6.2f} captures/s wall "
              f"(x{wall / wall_w:.2f} vs [1]; includes spawning the workers), load avg {load:.1f}")


if __name__ == "__main__":
    main()
