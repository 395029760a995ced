"""End-to-end throughput: captures/s of ``sunkit measure --masks model`` against a plain chain, side by side.

Usage::

    .venv/bin/python benchmarks/bench_throughput.py data/benchmark/samples.csv [--captures 60]
        [--workers 2] [--config YAML] [--out benchmarks/results/throughput.json]

Three measurements in one run, on the first ``--captures`` rows of the manifest (repeated when the
manifest is shorter):

1. **sunkit, end to end**: the real command, ``sunkit measure SAMPLES --masks model --workers W
   --no-report`` in a fresh process, on N/2 and on N captures. The difference of the two wall times
   is the time of N/2 captures once started (read -> segment -> measure -> tables); the rest of the
   N/2 run is start-up (imports, workers, model loading, the first capture's latency). The run's
   ``report.html`` (``sunkit.run_report.write_run_report``, what ``measure`` does last unless
   ``--no-report``) is timed on its own, in a fresh process, on the N-capture run. Also each run's
   peak memory (``ru_maxrss``, MB, of the process or its largest Dask worker): equal for N/2 and N
   when memory does not grow with the manifest.
2. **Per-stage split** (one process, one thread, the default predictor, each stage timed per
   capture): read, segment, measure, and the tables at the end; per backend (``torch``, ``onnx``).
3. **The plain chain** a user would write, in one process with torch's default threads: read, the
   same shipped model through torch eager (the same predictor with ``backend="torch"``), then an
   Open3D denoise-and-measure (:func:`sunkit.measure.plain.plain_open3d_chain`: back-projection,
   ``voxel_down_sample``, ``remove_statistical_outlier``, PCA; the extent along the principal axes
   as the number), and a pandas table at the end.

Targets: sunkit >= 8 captures/s once started on 2 cores, start-up <= 3 s, >= 2x the plain
chain. Run it on an otherwise idle machine; the numbers are printed and written as JSON.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _manifest(samples: Path, n: int, out: Path) -> Path:
    """The first ``n`` rows of ``samples`` (cycled when shorter), paths made absolute, as a new CSV."""
    import pandas as pd

    df = pd.read_csv(samples, dtype=str, keep_default_na=False)
    base = samples.resolve().parent
    for c in ("color", "depth", "intrinsics", "labels"):
        if c in df:
            df[c] = [str((base / v).resolve()) if v else v for v in df[c]]
    reps = -(-n // len(df))
    big = pd.concat([df] * reps, ignore_index=True).iloc[:n].copy()
    if reps > 1:  # repeated rows become new plants, so the manifest stays valid
        big["plant_id"] = [f"{p}_r{i // len(df)}" for i, p in enumerate(big["plant_id"])]
    out.parent.mkdir(parents=True, exist_ok=True)
    big.to_csv(out, index=False)
    return out


_WRAP = """
import resource, sys
rss_file = sys.argv.pop(1)
sys.argv[0] = "sunkit"
from sunkit.cli import main
try:
    main()
finally:
    mb = [resource.getrusage(w).ru_maxrss / 1024 for w in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN)]
    open(rss_file, "w").write(f"{max(mb):.1f}")
"""


def _sunkit_run(manifest: Path, out: Path, workers: int, config: Path | None = None) -> tuple[float, float]:
    """Wall seconds and peak RSS (MB; of the process, or of its largest Dask worker) of
    ``sunkit measure --masks model [--config CONFIG]`` in a fresh process."""
    env = dict(os.environ, OMP_NUM_THREADS="1" if workers > 1 else os.environ.get("OMP_NUM_THREADS", ""))
    env = {k: v for k, v in env.items() if v != ""}
    rss_file = out.with_suffix(".rss")
    cmd = [sys.executable, "-c", _WRAP, str(rss_file), "measure", str(manifest), "--out", str(out), "--masks", "model",
           "--workers", str(workers), "--quiet", "--no-report", *(["--config", str(config)] if config else [])]
    t = time.perf_counter()
    subprocess.run(cmd, check=True, env=env, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t, float(rss_file.read_text())


def _report_s(out: Path) -> float:
    """Wall seconds of writing ``out/report.html`` in a fresh process (imports included)."""
    code = "import sys; from sunkit.run_report import write_run_report; write_run_report(sys.argv[1])"
    t = time.perf_counter()
    subprocess.run([sys.executable, "-c", code, str(out)], check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t


def _stage_split(manifest: Path, backend: str) -> dict:
    """Per-stage seconds of the chain in this process, one thread."""
    import pandas as pd
    import torch

    from sunkit.batch.tables import format_table
    from sunkit.io import read_capture, read_samples
    from sunkit.measure import measure_view
    from sunkit.seg.predict import load_predictor
    from sunkit.seg.predict_config import PredictConfig

    torch.set_num_threads(1)
    df = read_samples(manifest)
    t = time.perf_counter()
    pred = load_predictor(config=PredictConfig(backend=backend))
    load_s = time.perf_counter() - t
    stages = {"read": 0.0, "segment": 0.0, "measure": 0.0, "tables": 0.0}
    rows = []
    for r in df.itertuples():
        t0 = time.perf_counter()
        cap = read_capture(r.color, r.depth, r.intrinsics, plant_id=r.plant_id, view=r.view)
        t1 = time.perf_counter()
        masks = pred.predict(cap.color, view=r.view).masks
        t2 = time.perf_counter()
        m = measure_view(cap, masks, view=r.view)
        t3 = time.perf_counter()
        stages["read"] += t1 - t0
        stages["segment"] += t2 - t1
        stages["measure"] += t3 - t2
        rows.append({"plant_id": m.plant_id, "view": m.view, "diameter_mm": m.diameter_mm,
                     "thickness_mm": m.thickness_mm})
    t = time.perf_counter()
    format_table(pd.DataFrame(rows))
    stages["tables"] = time.perf_counter() - t
    n = len(df)
    return {"backend": backend, "captures": n, "model_load_s": round(load_s, 3),
            "ms_per_capture": {k: round(1000 * v / n, 1) for k, v in stages.items()},
            "captures_per_s_one_core": round(n / sum(stages.values()), 3)}


def _plain_chain(manifest: Path) -> dict:
    """The plain chain (module docstring): captures/s in one process, torch's default threads."""
    import numpy as np
    import pandas as pd

    from sunkit.io import read_capture, read_samples
    from sunkit.measure.plain import plain_open3d_chain
    from sunkit.seg.predict import load_predictor
    from sunkit.seg.predict_config import PredictConfig

    df = read_samples(manifest)
    t = time.perf_counter()
    pred = load_predictor(config=PredictConfig(backend="torch"))
    load_s = time.perf_counter() - t
    rows = []
    t = time.perf_counter()
    for r in df.itertuples():
        cap = read_capture(r.color, r.depth, r.intrinsics, plant_id=r.plant_id, view=r.view)
        masks = pred.predict(cap.color, view=r.view).masks
        region = masks[0] if r.view == "front" else masks[1]
        value = float("nan")
        if region.sum() >= 20:
            try:
                pose = plain_open3d_chain(cap.depth_mm(), region, cap.intrinsics)
                ext = np.ptp(pose.points, axis=0)
                value = float(ext[0] if r.view == "front" else ext[2])
            except Exception:  # the plain chain has no error handling of its own; count the capture
                pass
        rows.append({"plant_id": r.plant_id, "view": r.view, "value_mm": value})
    pd.DataFrame(rows).to_csv(os.devnull, index=False)
    wall = time.perf_counter() - t
    return {"captures": len(df), "model_load_s": round(load_s, 3), "wall_s": round(wall, 2),
            "captures_per_s": round(len(df) / wall, 3)}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("samples", type=Path)
    p.add_argument("--captures", type=int, default=60)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--split-captures", type=int, default=20, help="captures of the per-stage split")
    p.add_argument("--skip", nargs="*", default=[], choices=["sunkit", "split", "plain"])
    p.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "throughput.json")
    p.add_argument("--config", type=Path, default=None, help="MeasureConfig settings for the end-to-end runs")
    ns = p.parse_args(argv)
    result: dict = {"command": " ".join(["python", "benchmarks/bench_throughput.py",
                                         *(argv if argv is not None else sys.argv[1:])]),
                    "cpus": os.cpu_count(), "load_average_start": os.getloadavg()}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        half = _manifest(ns.samples, ns.captures // 2, tmp / "half.csv")
        full = _manifest(ns.samples, ns.captures, tmp / "full.csv")
        split = _manifest(ns.samples, ns.split_captures, tmp / "split.csv")
        if "sunkit" not in ns.skip:
            _sunkit_run(half, tmp / "warm", ns.workers, ns.config)  # the ONNX export cache and the page cache, once
            t_half, rss_half = _sunkit_run(half, tmp / "run_half", ns.workers, ns.config)
            t_full, rss_full = _sunkit_run(full, tmp / "run_full", ns.workers, ns.config)
            n_half, n_full = ns.captures // 2, ns.captures
            per = (t_full - t_half) / (n_full - n_half)
            result["sunkit"] = {"workers": ns.workers, "wall_s": {str(n_half): round(t_half, 2), str(n_full): round(t_full, 2)},
                                "captures_per_s_once_started": round(1 / per, 3),
                                "start_up_s": round(t_half - n_half * per, 2),
                                "peak_rss_mb": {str(n_half): rss_half, str(n_full): rss_full},
                                "report_s": round(_report_s(tmp / "run_full"), 2)}
            print(f"sunkit measure --workers {ns.workers}: {1 / per:.2f} captures/s once started, "
                  f"start-up {t_half - n_half * per:.1f} s (wall {t_half:.1f} s / {n_half}, {t_full:.1f} s / {n_full}); "
                  f"peak RSS {rss_half:.0f} MB / {n_half}, {rss_full:.0f} MB / {n_full}; "
                  f"report.html {result['sunkit']['report_s']:.1f} s", flush=True)
        if "split" not in ns.skip:
            result["split"] = [_stage_split(split, b) for b in ("torch", "onnx")]
            for s in result["split"]:
                print(f"stages, one core, backend {s['backend']}: {s['ms_per_capture']} ms/capture "
                      f"({s['captures_per_s_one_core']:.2f} captures/s), model load {s['model_load_s']:.2f} s", flush=True)
        if "plain" not in ns.skip:
            result["plain"] = _plain_chain(full)
            print(f"plain chain (torch eager + Open3D, one process): {result['plain']['captures_per_s']:.2f} captures/s",
                  flush=True)
    if "sunkit" in result and "plain" in result:
        result["ratio_sunkit_over_plain"] = round(
            result["sunkit"]["captures_per_s_once_started"] / result["plain"]["captures_per_s"], 3)
        print(f"sunkit / plain: {result['ratio_sunkit_over_plain']:.2f}x (target >= 2)")
    result["load_average_end"] = os.getloadavg()
    ns.out.parent.mkdir(parents=True, exist_ok=True)
    ns.out.write_text(json.dumps(result, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
