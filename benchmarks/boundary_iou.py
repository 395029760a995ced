"""Which disc-edge mask metric ranks edge models by their thickness: mask IoU, Boundary IoU, contour distance.

Usage::

    .venv/bin/python benchmarks/boundary_iou.py [EVAL_DIR ...] [--d-px 2] [--csv OUT]

Each ``EVAL_DIR`` is an ``edge_learning_curve.py eval`` folder (default: every
``runs/lc_eval/tune_*`` folder with a ``summary.json``, the held-out side views of
``data/lc_eval/tune_s777``; folders with the same thickness MAPE, plant count and mean IoU, one
model scored twice, are counted once). For every
side view it compares the predicted disc-edge mask (``segment/`` labels) with the label mask:

- mask IoU;
- Boundary IoU (Cheng et al., 2021): the IoU of the pixels of each mask within ``d`` px of that
  mask's own contour (``mask & ~erode(mask, d)``); an empty prediction scores 0;
- the symmetric mean contour distance (px): the mean distance from each contour pixel of one mask
  to the other's contour, averaged over both directions; views with an empty mask are left out
  (their count is reported).

It prints one row per model (means over views, beside its held-out thickness MAPE from
``summary.json``) and the Spearman rank correlation of each metric with the thickness MAPE across
the models (benchmarks/segmentation.md, "Which mask metric tracks the thickness").
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import cv2
import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]


def _contour(mask: np.ndarray, d: int) -> np.ndarray:
    """Pixels of ``mask`` ((H, W) bool) within ``d`` px of its contour."""
    k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * d + 1, 2 * d + 1))
    return mask & ~cv2.erode(mask.astype(np.uint8), k, borderType=cv2.BORDER_CONSTANT, borderValue=0).astype(bool)


def view_metrics(pred: np.ndarray, gt: np.ndarray, d_px: int) -> dict:
    """Mask IoU, Boundary IoU at ``d_px`` and symmetric mean contour distance (px) of two (H, W) bool masks."""
    union = (pred | gt).sum()
    iou = float((pred & gt).sum() / union) if union else np.nan
    bp, bg = _contour(pred, d_px), _contour(gt, d_px)
    bu = (bp | bg).sum()
    biou = float((bp & bg).sum() / bu) if bu else np.nan
    dist = np.nan
    if pred.any() and gt.any():
        cp, cg = _contour(pred, 1), _contour(gt, 1)
        to_p = cv2.distanceTransform((~cp).astype(np.uint8), cv2.DIST_L2, 3)
        to_g = cv2.distanceTransform((~cg).astype(np.uint8), cv2.DIST_L2, 3)
        dist = 0.5 * (float(to_p[cg].mean()) + float(to_g[cp].mean()))
    return {"iou": iou, "boundary_iou": biou, "contour_px": dist}


def model_metrics(eval_dir: Path, d_px: int) -> dict:
    """Means over the side views of one eval folder, with its thickness MAPE."""
    from sunkit.io import rasterize_labels, read_labels, read_samples

    seg = read_samples(eval_dir / "segment" / "samples.csv")
    rows = []
    for r in seg.itertuples(index=False):
        h, w = int(r.height), int(r.width)
        gt = rasterize_labels(read_labels(r.gt_labels), h, w)[1]
        pred = rasterize_labels(read_labels(r.labels), h, w)[1] if r.labels else np.zeros_like(gt)
        rows.append(view_metrics(pred, gt, d_px))
    df = pd.DataFrame(rows)
    summary = json.loads((eval_dir / "summary.json").read_text())
    return {
        "model": eval_dir.name, "edge": summary["edge"], "views": len(df),
        "thickness_mape": summary["thickness_mape"], "plants_with_thickness": summary["plants_with_thickness"],
        "iou": round(float(df["iou"].fillna(0).mean()), 4),
        "boundary_iou": round(float(df["boundary_iou"].fillna(0).mean()), 4),
        "contour_px": round(float(df["contour_px"].mean()), 3),
        "contour_missing": int(df["contour_px"].isna().sum()),
    }


def spearman(a: pd.Series, b: pd.Series) -> float:
    """Spearman rank correlation of two series (average ranks for ties)."""
    return float(np.corrcoef(a.rank().to_numpy(), b.rank().to_numpy())[0, 1])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dirs", nargs="*", type=Path)
    ap.add_argument("--d-px", type=int, default=2, help="Boundary IoU width d (px).")
    ap.add_argument("--csv", type=Path, help="Also write the table here.")
    ns = ap.parse_args(argv)
    dirs = ns.dirs or sorted(p.parent for p in (ROOT / "runs" / "lc_eval").glob("tune_*/summary.json"))
    seen, rows = set(), []
    for d in dirs:
        # the same model scored again (another date, backend) gives the same thickness and mean IoU
        summary = json.loads((d / "summary.json").read_text())
        key = (summary["thickness_mape"], summary["plants_with_thickness"], round(summary["edge_iou_mean"], 3))
        if key in seen:
            continue
        seen.add(key)
        rows.append(model_metrics(d, ns.d_px))
    table = pd.DataFrame(rows).sort_values("thickness_mape")
    print(table.to_string(index=False))
    mape = table["thickness_mape"]
    corr = {"iou": -spearman(table["iou"], mape), "boundary_iou": -spearman(table["boundary_iou"], mape),
            "contour_px": spearman(table["contour_px"], mape)}
    print("\nrank correlation with lower thickness MAPE (1: the metric orders the models exactly as the thickness):")
    for k, v in corr.items():
        print(f"  {k:13s} {v:+.3f}")
    if ns.csv:
        table.to_csv(ns.csv, index=False)
        ns.csv.with_suffix(".json").write_text(json.dumps({"d_px": ns.d_px, "models": len(table),
                                                             "rank_correlation": corr}, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
