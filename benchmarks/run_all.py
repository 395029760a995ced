"""Run the benchmarks that need no prepared dataset, one after another (``make bench``).

    .venv/bin/python benchmarks/run_all.py [--quick]

Each script prints its own side-by-side table; this runner only sequences them and stops at the
first failure. The dataset-based runs (``eval_segmentation.py data/benchmark``,
``accuracy_measure.py data/benchmark``, ``bench_measure.py data/benchmark``) need the ``benchmark``
card first (``sunkit dataset build benchmark --out data/benchmark``). The results are in
``benchmarks/measurement.md``, ``benchmarks/segmentation.md`` and ``benchmarks/speed.md``.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repeats and plants")
    ns = ap.parse_args(argv)
    q = ns.quick
    runs = [
        ["bench_measure.py", "--repeats", "5" if q else "15", "--captures", "4" if q else "6"],
        ["independent_scenes.py", "--plants", "10" if q else "40", "--seed", "1", "--fuse", "front"],
        ["bench_synth.py", "--plants", "3" if q else "6", "--workers", "2"],
        ["bench_latency.py", "--sizes", "320", "640", "--repeats", "20" if q else "30"],
    ]
    for args in runs:
        print(f"\n=== benchmarks/{' '.join(args)}", flush=True)
        rc = subprocess.call([sys.executable, str(HERE / args[0]), *args[1:]])
        if rc:
            print(f"benchmarks/{args[0]} failed with exit code {rc}", file=sys.stderr)
            return rc
    return 0


if __name__ == "__main__":
    sys.exit(main())
