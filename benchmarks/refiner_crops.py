"""Disc-edge masks of the model and of a refiner on held-out refiner crops: IoU, precision, recall.

Usage::

    .venv/bin/python benchmarks/refiner_crops.py REFINER.pt CACHE.npz [--thresholds 0.5 0.8] [--model-thresholds 0.6 0.7]
        [--intersect P_MODEL P_REFINED ...]

``CACHE.npz`` comes from ``sunkit refine cache`` on scenes the refiner did not train
on. For every view, over the crops that show disc edge, the script prints the mean IoU against the
labels, the share of crops with IoU above 0.5, and the median precision and recall, all on the
``R x R`` grid of the cache, for the model's edge probability and for the refined one at each
threshold (and, with ``--intersect``, for pixels above a threshold of each).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sunkit.seg.refine import EDGE, load_refiner  # noqa: E402


def mask_stats(pred: np.ndarray, label: np.ndarray) -> dict:
    """Mean IoU, share of IoU > 0.5, median precision and recall of ``(N, R, R)`` bool masks."""
    n = len(pred)
    tp = (pred & label).reshape(n, -1).sum(1)
    a, b = pred.reshape(n, -1).sum(1), label.reshape(n, -1).sum(1)
    iou = tp / np.maximum(a + b - tp, 1)
    return {"iou": float(iou.mean()), "iou_gt_0.5": float((iou > 0.5).mean()),
            "precision": float(np.median(tp / np.maximum(a, 1))), "recall": float(np.median(tp / np.maximum(b, 1)))}


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("refiner")
    p.add_argument("cache")
    p.add_argument("--thresholds", type=float, nargs="+", default=[0.5, 0.8])
    p.add_argument("--model-thresholds", type=float, nargs="+", default=[0.6, 0.7])
    p.add_argument("--intersect", type=float, nargs=2, action="append", default=[], metavar=("P_MODEL", "P_REFINED"),
                   help="also the pixels above both thresholds (model AND refined); repeatable")
    p.add_argument("--threads", type=int, default=2)
    ns = p.parse_args(argv)
    torch.set_num_threads(ns.threads)
    ref = load_refiner(ns.refiner)
    d = np.load(ns.cache)
    x = torch.from_numpy(d["x"]).float() / 255
    label = d["y"][:, EDGE] > 127
    with torch.inference_mode():
        prob = torch.sigmoid(torch.cat([ref(x[i:i + 32]) for i in range(0, len(x), 32)]))[:, 0].numpy()
    model = x[:, 4].numpy()
    print(f"{ns.refiner} on {ns.cache}")
    print("| view | mask | crops | mean IoU | IoU > 0.5 | precision (median) | recall (median) |")
    print("|---|---|---|---|---|---|---|")
    for view in np.unique(d["view"]):
        sel = (d["view"] == view) & label.reshape(len(label), -1).any(1)
        rows = [(f"model, threshold {t}", model[sel] > t) for t in ns.model_thresholds]
        rows += [(f"refined, threshold {t}", prob[sel] > t) for t in ns.thresholds]
        rows += [(f"model > {a} and refined > {b}", (model[sel] > a) & (prob[sel] > b)) for a, b in ns.intersect]
        for name, m in rows:
            s = mask_stats(m, label[sel])
            print(f"| {view} | {name} | {int(sel.sum())} | {s['iou']:.3f} | {s['iou_gt_0.5']:.2f} | "
                  f"{s['precision']:.3f} | {s['recall']:.3f} |")


if __name__ == "__main__":
    main()
