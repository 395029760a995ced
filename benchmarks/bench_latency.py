"""CPU inference latency of the four segmentation variants, side by side in one run.

What it measures: one batch-1 forward (decoded outputs ``preds, proto``) at each input size, for every
variant, with PyTorch eager (BN folded, ``torch.inference_mode``, channels-last by default) and with ONNX
Runtime (CPU execution provider, graph optimisations on), both limited to ``--threads`` intra-op threads.
Timings are taken one backend at a time, with the variants interleaved round-robin (repeat r runs
every variant once) so that background load on a shared machine hits all variants alike; idle threads
sleep instead of spinning (``OMP_WAIT_POLICY=PASSIVE``, ORT ``allow_spinning=0``; ``--spin`` restores
the defaults), because on a loaded 2-core machine spinning threads starve the next model run. The
table reports the median and the minimum over ``--repeats`` timed runs after ``--warmup`` untimed ones,
and the ratio of each variant's median to the baseline's (``yolo11n-seg``) median in the same run. ``cpu ms`` is the median process CPU time of one
forward (all threads, spin-waiting included): less sensitive to other processes than wall time.

Usage::

    .venv/bin/python benchmarks/bench_latency.py                      # 640 and 320, torch + onnx
    .venv/bin/python benchmarks/bench_latency.py --sizes 320 --repeats 30 --backends torch
    .venv/bin/python benchmarks/bench_latency.py --json bench.json

Not a test: latency depends on the machine and on its load; the script prints the conditions.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import platform
import statistics
import tempfile
import time
from pathlib import Path

BASELINE = "yolo11n-seg"
VARIANTS = ("yolo11n-seg", "yolo11n-seg-ckmb", "yolo11n-seg-ladh", "mbla-yolo")


def _parse_args() -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--sizes", type=int, nargs="+", default=[640, 320], help="square input sizes (px)")
    p.add_argument("--variants", nargs="+", default=list(VARIANTS))
    p.add_argument("--backends", default="torch,onnx", help="comma list of torch, onnx")
    p.add_argument("--threads", type=int, default=2, help="intra-op threads of each backend")
    p.add_argument("--repeats", type=int, default=30, help="timed runs per variant (>= 20)")
    p.add_argument("--warmup", type=int, default=5, help="untimed runs per variant first")
    p.add_argument("--classes", type=int, default=2)
    p.add_argument("--no-channels-last", action="store_true", help="torch: keep NCHW memory format")
    p.add_argument(
        "--spin",
        action="store_true",
        help="let idle threads spin (OpenMP active wait, ORT allow_spinning); off by default because "
        "spinning threads of one backend or session starve the next one on a shared 2-core machine",
    )
    p.add_argument("--json", type=Path, default=None, help="also write the results here")
    args = p.parse_args()
    if args.repeats < 20:
        p.error("--repeats must be >= 20")
    return args


def main() -> None:
    args = _parse_args()
    os.environ.setdefault("OMP_NUM_THREADS", str(args.threads))
    if not args.spin:  # must be set before torch loads its OpenMP runtime
        os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    import numpy as np
    import onnxruntime as ort
    import torch

    from sunkit.seg.export import export_onnx
    from sunkit.seg.model import build_model

    logging.getLogger("torch.onnx").setLevel(logging.ERROR)
    torch.set_num_threads(args.threads)
    torch.set_num_interop_threads(1)
    backends = [b.strip() for b in args.backends.split(",") if b.strip()]
    channels_last = not args.no_channels_last
    rng = np.random.default_rng(0)
    results = []
    load_before = os.getloadavg()
    with tempfile.TemporaryDirectory() as tmp:
        for size in args.sizes:
            x_np = rng.random((1, 3, size, size), dtype=np.float32)
            runners = {}
            for variant in args.variants:
                model = build_model(variant, num_classes=args.classes).eval().fuse()
                if "torch" in backends:
                    m = model.to(memory_format=torch.channels_last) if channels_last else model
                    x_t = torch.from_numpy(x_np)
                    if channels_last:
                        x_t = x_t.contiguous(memory_format=torch.channels_last)

                    def run_torch(m=m, x_t=x_t):
                        with torch.inference_mode():
                            m(x_t)

                    runners[("torch", variant)] = run_torch
                if "onnx" in backends:
                    path = export_onnx(model, Path(tmp) / f"{variant}_{size}.onnx", imgsz=size)
                    opts = ort.SessionOptions()
                    opts.intra_op_num_threads = args.threads
                    opts.inter_op_num_threads = 1
                    opts.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
                    opts.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
                    opts.add_session_config_entry(
                        "session.intra_op.allow_spinning", "1" if args.spin else "0"
                    )
                    sess = ort.InferenceSession(str(path), opts, providers=["CPUExecutionProvider"])

                    def run_onnx(sess=sess, x_np=x_np):
                        sess.run(None, {"images": x_np})

                    runners[("onnx", variant)] = run_onnx
            for run in runners.values():
                for _ in range(args.warmup):
                    run()
            times = {k: [] for k in runners}
            cpu_times = {k: [] for k in runners}
            for backend in backends:  # one backend at a time, variants interleaved round-robin
                keys = [k for k in runners if k[0] == backend]
                for _ in range(args.repeats):
                    for key in keys:
                        c0 = time.process_time()
                        t0 = time.perf_counter()
                        runners[key]()
                        times[key].append(time.perf_counter() - t0)
                        cpu_times[key].append(time.process_time() - c0)
            for backend in backends:
                base = statistics.median(times[(backend, BASELINE)]) if (backend, BASELINE) in times else None
                for variant in args.variants:
                    ts = times[(backend, variant)]
                    med = statistics.median(ts)
                    results.append(
                        {
                            "size_px": size,
                            "backend": backend,
                            "variant": variant,
                            "median_ms": 1e3 * med,
                            "min_ms": 1e3 * min(ts),
                            "cpu_median_ms": 1e3 * statistics.median(cpu_times[(backend, variant)]),
                            "ratio_to_baseline": med / base if base else float("nan"),
                        }
                    )
    load_after = os.getloadavg()
    cond = {
        "cpu": platform.processor() or platform.machine(),
        "cpu_count": os.cpu_count(),
        "threads": args.threads,
        "torch": torch.__version__,
        "onnxruntime": ort.__version__,
        "channels_last": channels_last,
        "spin": args.spin,
        "OMP_WAIT_POLICY": os.environ.get("OMP_WAIT_POLICY", ""),
        "repeats": args.repeats,
        "warmup": args.warmup,
        "num_classes": args.classes,
        "loadavg_1min_before": load_before[0],
        "loadavg_1min_after": load_after[0],
    }
    print("conditions: " + ", ".join(f"{k}={v}" for k, v in cond.items()))
    print(
        f"{'size':>5} {'backend':<7} {'variant':<18} {'median ms':>10} {'min ms':>8} {'/baseline':>10} {'cpu ms':>8}"
    )
    for r in results:
        print(
            f"{r['size_px']:>5} {r['backend']:<7} {r['variant']:<18} {r['median_ms']:>10.1f} "
            f"{r['min_ms']:>8.1f} {r['ratio_to_baseline']:>10.3f} {r['cpu_median_ms']:>8.1f}"
        )
    for size in args.sizes:
        for backend in backends:
            row = [r for r in results if r["size_px"] == size and r["backend"] == backend]
            mbla = [r for r in row if r["variant"] == "mbla-yolo"]
            if mbla:
                print(
                    f"mbla-yolo / {BASELINE} @ {size} ({backend}): {mbla[0]['ratio_to_baseline']:.3f} (target <= 0.85)"
                )
    if args.json:
        args.json.write_text(json.dumps({"conditions": cond, "results": results}, indent=2))


if __name__ == "__main__":
    main()
