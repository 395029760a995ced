"""Does the ONNX Runtime backend segment like torch? Every capture of a manifest, both backends.

Usage::

    .venv/bin/python benchmarks/onnx_backend_parity.py data/benchmark/samples.csv [--threads 1]
        [--out benchmarks/results/onnx_backend_parity.json]

The deployed predictor (shipped weights, edge model, all defaults) is loaded twice, once with
``backend="torch"`` and once with ``backend="onnx"``, and run on each capture (with its view). The
backends agree on a capture when they return the same detections (the same number, the same class
of each, in the same order) and every detection's instance mask has IoU >= 0.999 with torch's;
the class masks are compared too. The criterion of the issue: agreement on every capture of the
benchmark card, which is what lets ``onnx`` be the default backend. Printed and written as JSON,
with the seconds each backend spent in ``predict``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
IOU_MIN = 0.999


def _iou(a: np.ndarray, b: np.ndarray) -> float:
    union = np.logical_or(a, b).sum()
    return 1.0 if union == 0 else float(np.logical_and(a, b).sum() / union)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("samples", type=Path)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--limit", type=int, default=None, help="only the first N captures")
    p.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "onnx_backend_parity.json")
    ns = p.parse_args(argv)
    import torch

    from sunkit.io import read_color, read_samples
    from sunkit.seg.predict import load_predictor
    from sunkit.seg.predict_config import PredictConfig

    torch.set_num_threads(ns.threads)
    df = read_samples(ns.samples)
    if ns.limit:
        df = df.iloc[: ns.limit]
    ref = load_predictor(config=PredictConfig(backend="torch"))
    fast = load_predictor(config=PredictConfig(backend="onnx"))
    seconds = {"torch": 0.0, "onnx": 0.0}
    rows, disagree = [], []
    for r in df.itertuples():
        color = read_color(r.color)
        t = time.perf_counter()
        a = ref.predict(color, view=r.view)
        seconds["torch"] += time.perf_counter() - t
        t = time.perf_counter()
        b = fast.predict(color, view=r.view)
        seconds["onnx"] += time.perf_counter() - t
        same = len(a.classes) == len(b.classes) and np.array_equal(a.classes, b.classes)
        ious = [_iou(x, y) for x, y in zip(a.instance_masks, b.instance_masks, strict=False)] if same else []
        class_ious = [_iou(a.masks[c], b.masks[c]) for c in range(a.masks.shape[0])]
        score_diff = float(np.abs(a.scores - b.scores).max()) if same and len(a.scores) else 0.0
        ok = same and all(v >= IOU_MIN for v in ious)
        rows.append({"plant_id": r.plant_id, "view": r.view, "n_torch": len(a.classes), "n_onnx": len(b.classes),
                     "same_detections": bool(same), "min_instance_iou": min(ious, default=1.0),
                     "class_mask_iou": class_ious, "max_score_diff": score_diff, "agree": bool(ok)})
        if not ok:
            disagree.append(f"{r.plant_id} {r.view}")
    n = len(rows)
    inst = [x["min_instance_iou"] for x in rows if x["same_detections"]]
    result = {
        "command": " ".join(["python", "benchmarks/onnx_backend_parity.py", *(argv if argv is not None else sys.argv[1:])]),
        "captures": n,
        "agree": sum(x["agree"] for x in rows),
        "same_detections": sum(x["same_detections"] for x in rows),
        "min_instance_iou": min(inst, default=float("nan")),
        "min_class_mask_iou": min(min(x["class_mask_iou"]) for x in rows) if rows else float("nan"),
        "max_score_diff": max((x["max_score_diff"] for x in rows), default=0.0),
        "disagree": disagree,
        "predict_s": {k: round(v, 2) for k, v in seconds.items()},
        "threads": ns.threads,
        "rows": rows,
    }
    ns.out.parent.mkdir(parents=True, exist_ok=True)
    ns.out.write_text(json.dumps(result, indent=1) + "\n")
    print(f"{result['agree']}/{n} captures agree (same detections, instance mask IoU >= {IOU_MIN}); "
          f"same detections {result['same_detections']}/{n}; min instance IoU {result['min_instance_iou']:.5f}; "
          f"min class-mask IoU {result['min_class_mask_iou']:.5f}; max score diff {result['max_score_diff']:.2e}")
    print(f"predict time, {ns.threads} thread(s): torch {seconds['torch']:.1f} s, onnx {seconds['onnx']:.1f} s "
          f"({seconds['torch'] / max(seconds['onnx'], 1e-9):.2f}x)")
    if disagree:
        print("disagree:", ", ".join(disagree))
    return 0 if not disagree else 1


if __name__ == "__main__":
    sys.exit(main())
