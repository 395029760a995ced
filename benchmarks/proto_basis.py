"""What limits the edge model's band mask: its prototype basis or its coefficients.

For each labelled zoom crop of a crop set (``sunkit synth-crops``), the edge model's prototypes
``P [32, h/4, w/4]`` and its top detection's coefficients ``c`` give the model's mask logits
``c . P``. The best coefficients ``c*`` for the same prototypes (logistic regression of the ground
truth's per-cell coverage on ``P``, inside the ground truth's box grown by two cells, L-BFGS from
``c``) give the best mask that basis can express. Both are scored at prototype resolution against
the ground truth (cells more than half covered): IoU inside the box and the relative L1 distance of
the band's width profile (:func:`sunkit.seg.loss.band_profiles`, what the thickness is read from).
The ground truth itself, as per-cell coverage, scores IoU 1 and profile 0 by construction.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/proto_basis.py data/edge_crops/abl_eval_s7777 --out runs/proto_basis.csv [--edge PT]

``benchmarks/segmentation.md``, "The prototype basis".
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pandas as pd
import torch
import torch.nn.functional as F
from PIL import Image

from sunkit.batch.capture import masks_from_labels
from sunkit.seg.letterbox import letterbox
from sunkit.seg.loss import band_profiles
from sunkit.seg.nms import non_max_suppression
from sunkit.seg.predict import load_predictor
from sunkit.seg.predict_config import PredictConfig


def _scores(logits: torch.Tensor, target: torch.Tensor, box: torch.Tensor) -> tuple[float, float]:
    """IoU inside ``box`` and the relative width-profile distance of ``logits`` against ``target``
    (per-cell coverage), at prototype resolution."""
    truth = target > 0.5
    mask = torch.sigmoid(logits) > 0.5
    iou = float((mask & truth & box).sum() / max(((mask | truth) & box).sum(), 1))
    pred, ref = band_profiles((torch.sigmoid(logits) * box)[None], (truth & box).float()[None])
    return iou, float((pred - ref).abs().sum() / ref.sum().clamp(min=1.0))


def crop_scores(edge, color: np.ndarray, gt: np.ndarray) -> dict | None:
    """Model and best-coefficient scores of one crop (``color`` (H, W, 3) uint8, ``gt`` (H, W) bool
    band mask); None when the model detects nothing or the band vanishes at prototype resolution."""
    cfg = edge.config
    img, ratio, pad = letterbox(color, (cfg.imgsz, cfg.imgsz), auto=cfg.auto, stride=32)
    gt_img = letterbox(np.repeat(gt.astype(np.uint8)[..., None] * 255, 3, 2), (cfg.imgsz, cfg.imgsz),
                       auto=cfg.auto, stride=32, color=(0, 0, 0))[0][..., 0] / 255.0
    x = np.ascontiguousarray(img.transpose(2, 0, 1)[None], dtype=np.float32) / 255.0
    preds, proto = edge._forward(x)
    det = non_max_suppression(preds, conf=0.05, iou=cfg.iou, max_det=10, nc=preds.shape[1] - 4 - proto.shape[1])[0]
    if not len(det):
        return None
    basis = torch.from_numpy(proto[0])
    mh, mw = basis.shape[1:]
    target = F.adaptive_avg_pool2d(torch.from_numpy(gt_img).float()[None, None], (mh, mw))[0, 0]
    rows, cols = np.nonzero(target.numpy() > 0.5)
    if len(rows) < 3:
        return None
    box = torch.zeros(mh, mw, dtype=torch.bool)
    box[max(rows.min() - 2, 0):rows.max() + 3, max(cols.min() - 2, 0):cols.max() + 3] = True
    c_model = torch.from_numpy(det[0, 6:].astype(np.float32))
    c = c_model.clone().requires_grad_(True)
    opt = torch.optim.LBFGS([c], max_iter=200, line_search_fn="strong_wolfe")

    def closure():
        opt.zero_grad()
        loss = F.binary_cross_entropy_with_logits(torch.einsum("k,khw->hw", c, basis)[box], target[box])
        loss.backward()
        return loss

    opt.step(closure)
    iou_m, prof_m = _scores(torch.einsum("k,khw->hw", c_model, basis), target, box)
    iou_o, prof_o = _scores(torch.einsum("k,khw->hw", c.detach(), basis), target, box)
    return {"iou_model": iou_m, "iou_best": iou_o, "profile_model": prof_m, "profile_best": prof_o,
            "band_cells": int(len(rows))}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("crops", type=Path, help="crop set folder (samples.csv of labelled side-view crops)")
    ap.add_argument("--out", type=Path, required=True, help="per-crop CSV")
    ap.add_argument("--edge", default="auto", help="edge model weights (default: the shipped one)")
    args = ap.parse_args()
    torch.set_num_threads(1)
    edge = load_predictor(None, PredictConfig(edge_weights=args.edge)).edge
    samples = pd.read_csv(args.crops / "samples.csv")
    rows = []
    for _, r in samples.iterrows():
        color = np.asarray(Image.open(args.crops / r["color"]).convert("RGB"))
        gt = masks_from_labels(args.crops / r["labels"], *color.shape[:2])[1]
        if gt.sum() < 20:
            continue
        got = crop_scores(edge, color, gt)
        if got is not None:
            rows.append({"plant_id": r["plant_id"], "thickness_mm": r["thickness_mm"], **got})
    table = pd.DataFrame(rows)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    table.to_csv(args.out, index=False, float_format="%.4f")
    print(f"{len(table)} crops of {len(samples)}")
    print(table.drop(columns=["plant_id"]).describe().loc[["mean", "25%", "50%", "75%"]].round(3).to_string())


if __name__ == "__main__":
    main()
