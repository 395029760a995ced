"""Per-capture time of sunkit's measurement chain vs a plain Open3D pipeline, side by side.

Usage::

    .venv/bin/python benchmarks/bench_measure.py [DATASET_DIR] [--repeats 15] [--captures 6]

For each capture (label masks), both are timed interleaved in the same process, single-threaded:

- ours: ``sunkit.measure.measure_view`` (back-projection with the organised outlier test, robust
  surface fit, fill, PCA pose, boundary ray intersection, diameter / thickness, flags);
- plain: back-projection of the measured region (the disc surface of a front view, the disc edge
  of a side view), Open3D ``voxel_down_sample`` (1 mm), ``remove_statistical_outlier``
  (20 neighbours, 2 sigma) and PCA (``sunkit.measure.plain_open3d_chain``);
- plain, both regions (side views): the plain chain on the disc edge and, separately, on the disc
  surface. Our side view reads both (the disc surface gives the head axis and widens the
  silhouette), so this is the like-for-like comparison; the first keeps the numbers of earlier runs
  comparable.

Prints the median of each and the ratio ours / plain per capture and overall (target <= 0.5).
Without a dataset folder, a synthetic 640x480 capture with a ~30k-pixel disc is ray-cast by
``sunkit.synth.independent``.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))


def _load(folder: Path | None, n: int):
    if folder is None:
        from sunkit.synth.independent import make_scene

        out = []
        for i, view in enumerate(["front", "side"] * ((n + 1) // 2)):
            sc = make_scene(np.random.default_rng(100 + i), view=view, camera="d435", diameter_mm=(220, 240),
                            distance_mm=(520, 560))
            out.append((sc.capture, sc.masks, view))
        return out[:n]
    from accuracy_measure import load_samples

    samples, _ = load_samples(folder)
    # the largest masks first: the budget is stated for a 640x480 capture with a ~30k-point mask
    samples.sort(key=lambda s: -int(s.masks[0 if s.view == "front" else 1].sum()))
    fronts = [s for s in samples if s.view == "front"][: (n + 1) // 2]
    sides = [s for s in samples if s.view == "side"][: n // 2]
    return [(s.capture, s.masks, s.view) for s in fronts + sides]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("folder", type=Path, nargs="?", default=None)
    ap.add_argument("--repeats", type=int, default=15)
    ap.add_argument("--captures", type=int, default=6)
    args = ap.parse_args(argv)
    import open3d as o3d

    from sunkit.measure import measure_view, plain_open3d_chain

    o3d.utility.set_verbosity_level(o3d.utility.VerbosityLevel.Error)
    caps = _load(args.folder, args.captures)
    rows = []
    for cap, masks, view in caps:
        cls = 0 if view == "front" else 1
        depth = cap.depth_mm()
        measure_view(cap, masks, view=view)  # warm-up
        plain_open3d_chain(depth, masks[cls], cap.intrinsics)
        # the other region, for the both-regions baseline (side views; too small a surface is skipped)
        other = masks[0] if view == "side" and int(masks[0].sum()) >= 30 else None
        t = {"ours_wall": [], "plain_wall": [], "ours_cpu": [], "plain_cpu": [], "other_cpu": []}
        for _ in range(args.repeats):
            w0, c0 = time.perf_counter(), time.process_time()
            vm = measure_view(cap, masks, view=view)
            w1, c1 = time.perf_counter(), time.process_time()
            plain_open3d_chain(cap.depth_mm(), masks[cls], cap.intrinsics)
            w2, c2 = time.perf_counter(), time.process_time()
            if other is not None:
                plain_open3d_chain(cap.depth_mm(), other, cap.intrinsics)
            c3 = time.process_time()
            t["ours_wall"].append(w1 - w0)
            t["plain_wall"].append(w2 - w1)
            t["ours_cpu"].append(c1 - c0)
            t["plain_cpu"].append(c2 - c1)
            t["other_cpu"].append(c3 - c2)
        med = {k: 1e3 * float(np.median(v)) for k, v in t.items()}
        h, w = cap.depth.shape
        rows.append(dict(capture=f"{cap.plant_id or '-'}/{view}", view=view, image=f"{w}x{h}",
                         mask_px=int(masks[cls].sum()), status=vm.status, **med))
    print("median per capture, single thread; cpu = process time (robust on a shared machine)")
    print(f"{'capture':14s} {'image':>9s} {'mask px':>8s} {'ours cpu':>9s} {'plain cpu':>10s} {'ratio':>6s} "
          f"{'ours wall':>10s} {'plain wall':>11s} {'ratio':>6s}")
    for r in rows:
        print(f"{r['capture']:14s} {r['image']:>9s} {r['mask_px']:8d} {r['ours_cpu']:9.1f} {r['plain_cpu']:10.1f} "
              f"{r['ours_cpu'] / r['plain_cpu']:6.2f} {r['ours_wall']:10.1f} {r['plain_wall']:11.1f} "
              f"{r['ours_wall'] / r['plain_wall']:6.2f}")
    for label, sel in (("front views", "front"), ("side views", "side"), ("all captures", None)):
        rs = [r for r in rows if sel is None or r["view"] == sel]
        if not rs:
            continue
        oc, pc = sum(r["ours_cpu"] for r in rs), sum(r["plain_cpu"] for r in rs)
        ow, pw = sum(r["ours_wall"] for r in rs), sum(r["plain_wall"] for r in rs)
        print(f"{label:13s}: cpu ours {oc:7.1f} ms vs plain {pc:7.1f} ms -> ratio {oc / pc:.2f}; "
              f"wall {ow:7.1f} vs {pw:7.1f} -> {ow / pw:.2f}  (target <= 0.5)")
        if sel == "side":
            bc = pc + sum(r["other_cpu"] for r in rs)
            print(f"{'':13s}  cpu ours {oc:7.1f} ms vs plain on both regions {bc:7.1f} ms -> ratio {oc / bc:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
