"""Which predicted mask costs the thickness: swap one class at a time between labels and predictions.

Usage::

    .venv/bin/python benchmarks/edge_mask_swap.py SEGMENT_DIR DATASET_DIR

``SEGMENT_DIR`` is the output of ``sunkit segment`` on ``DATASET_DIR/samples.csv`` (its
``samples.csv`` lists the predicted label files row by row, e.g. ``runs/NAME/segment`` of
``benchmarks/eval_segmentation.py``). Every side view is measured four times with
``sunkit.measure.measure_view``: label surface + label edge, predicted surface + predicted edge, and
the two mixtures. Prints the thickness MAPE vs the generator's truth (``DATASET_DIR/truth.csv``) of
each, over the views that give a value. A mixture close to the labels' row says that the other
class is the one that costs the accuracy.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("segment", type=Path)
    ap.add_argument("data", type=Path)
    args = ap.parse_args(argv)
    from accuracy_measure import load_samples

    from sunkit.io import rasterize_labels, read_labels
    from sunkit.measure import measure_view

    samples, truth = load_samples(args.data)
    truth = dict(zip(truth.plant_id, truth.thickness_mm, strict=True))
    pred = pd.read_csv(args.segment / "samples.csv", dtype={"plant_id": str})
    if len(pred) != len(samples):
        raise SystemExit(f"{args.segment / 'samples.csv'}: {len(pred)} rows, {args.data / 'samples.csv'} has {len(samples)}")
    combos = {"label surface + label edge": (0, 0), "predicted surface + predicted edge": (1, 1),
              "label surface + predicted edge": (0, 1), "predicted surface + label edge": (1, 0)}
    errs: dict[str, list[float]] = {k: [] for k in combos}
    for i, s in enumerate(samples):
        if s.view != "side":
            continue
        if pred.plant_id[i] != s.plant_id or pred.view[i] != s.view:
            raise SystemExit(f"{args.segment / 'samples.csv'} row {i}: {pred.plant_id[i]}/{pred.view[i]}, "
                             f"expected {s.plant_id}/{s.view}")
        h, w = s.capture.depth.shape
        lab = pred.labels[i]
        p = (rasterize_labels(read_labels(args.segment / lab), h, w) if isinstance(lab, str) and lab
             else np.zeros_like(s.masks))
        both = (s.masks, p)
        for name, (cs, ce) in combos.items():
            vm = measure_view(s.capture, np.stack([both[cs][0], both[ce][1]]), view="side")
            if vm.status == "ok" and np.isfinite(vm.thickness_mm):
                errs[name].append(abs(vm.thickness_mm / truth[s.plant_id] - 1.0))
    for name, e in errs.items():
        print(f"{name:36s} thickness MAPE {100 * np.mean(e):6.2f} %  ({len(e)} side views)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
