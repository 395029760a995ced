"""Segmentation quality and end-to-end measurement error of a weights file on a dataset folder.

Usage::

    .venv/bin/python benchmarks/eval_segmentation.py [DATA_DIR] [--weights PT] [--out DIR]
        [--imgsz N] [--conf 0.25] [--workers 1] [--limit N] [--no-oracle] [--no-e2e] [--card NAME]

``DATA_DIR`` defaults to ``data/benchmark`` (the ``benchmark`` card), ``--weights`` to the shipped
``sunkit/weights/mbla-yolo.pt``. Steps, each written under ``--out`` (default ``runs/eval_segmentation``):

1. ``seg_metrics.json``: box and mask P, R, mAP50, mAP50-95 per class (:func:`sunkit.seg.val.validate`
   on every labelled capture, reference procedure: one pass, masks at 1/4 of the letterboxed input);
   and ``seg_metrics_predictor.json``: the same statistics of the deployed predictor's output
   (:func:`sunkit.seg.val.validate_predictor`: masks at the original resolution, the second pass of a
   two-pass ``zoom`` predictor included; ``conf`` 0.001, ``max_det`` 30). The issue-6 mask targets are
   read from the predictor's metrics, the masks the measurement actually uses; both are printed;
2. ``segment/``: ``sunkit segment`` (:func:`sunkit.batch.segment.segment_samples`: masks at the original
   resolution, YOLO-seg polygons with confidence);
3. ``measure_model/``: ``sunkit measure --masks labels`` on the predicted labels
   (:func:`sunkit.batch.run_measure`), then ``eval_model/`` (:func:`sunkit.evaluation.evaluate_run` against
   ``measurements.csv`` and, when present, ``truth.csv``);
4. unless ``--no-oracle``: the same measurement from the ground-truth labels (``measure_oracle/``,
   ``eval_oracle/``), which separates segmentation error from geometry error;
5. ``summary.json``: the headline numbers and the issue-6 targets (mask mAP50 >= 0.95 disc surface,
   >= 0.90 disc edge; diameter MAPE <= 1.5 %, thickness MAPE <= 7 % vs truth with model masks).

``--model-card MD`` then writes the model card (``benchmarks/write_model_card.py``) from the weights and
this summary, so the shipped card is one command::

    .venv/bin/python benchmarks/eval_segmentation.py data/benchmark --model-card sunkit/weights/MODEL_CARD.md

``--limit N`` keeps the first N plants (all their views) for a quick check; ``--card`` verifies the
folder against a dataset card first.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import time
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
TARGETS = {"mask_map50_disc_surface": 0.95, "mask_map50_disc_edge": 0.90, "diameter_mape": 1.5, "thickness_mape": 7.0}


def _subset(data: Path, out: Path, limit: int | None) -> Path:
    """The manifest to use: the folder's own, or the first ``limit`` plants written under ``out``."""
    csv = data / "samples.csv"
    if limit is None:
        return csv
    from sunkit.io import read_samples, write_samples

    df = read_samples(csv)
    keep = list(dict.fromkeys(df["plant_id"]))[:limit]
    sub = out / "subset"
    sub.mkdir(parents=True, exist_ok=True)
    write_samples(df[df["plant_id"].isin(keep)], sub / "samples.csv")
    return sub / "samples.csv"


def _full_res_iou(pred_csv: Path, gt_csv: Path) -> dict:
    """IoU per class and view of the written prediction polygons vs the GT labels, at full resolution.

    Per ``{class}_{view}``: mean and min IoU, ``share_iou50`` (the share of captures at IoU >= 0.5, where
    a mask counts as found for mAP50) and the number of captures with that class in their labels.
    """
    import numpy as np

    from sunkit.io import CLASS_NAMES, rasterize_labels, read_intrinsics, read_labels, read_samples

    pred = read_samples(pred_csv).set_index(["plant_id", "view"])
    gt = read_samples(gt_csv)
    ious: dict = {}
    for r in gt.itertuples(index=False):
        if not r.labels or (r.plant_id, r.view) not in pred.index:
            continue
        plabels = pred.loc[(r.plant_id, r.view), "labels"]
        intr = read_intrinsics(r.intrinsics)
        g = rasterize_labels(read_labels(r.labels), intr.height, intr.width)
        q = rasterize_labels(read_labels(plabels), intr.height, intr.width) if plabels else np.zeros_like(g)
        for c, name in enumerate(CLASS_NAMES):
            if g[c].any():
                iou = float((g[c] & q[c]).sum() / (g[c] | q[c]).sum())
                ious.setdefault(f"{name}_{r.view}", []).append(iou)
    return {k: {"mean_iou": float(np.mean(v)), "min_iou": float(np.min(v)),
                "share_iou50": float(np.mean(np.asarray(v) >= 0.5)), "n": len(v)} for k, v in sorted(ious.items())}


def _mape(metrics_csv: Path) -> dict:
    m = pd.read_csv(metrics_csv)
    m = m[m["interval"] == "overall"].set_index("trait")
    return {f"{t}_{k}": float(m.loc[t, k]) for t in ("diameter", "thickness") if t in m.index
            for k in ("mape", "mae", "r2", "bias", "n")}


def _measure_and_evaluate(samples_csv: Path, data: Path, out: Path, tag: str, workers: int, plant_ids) -> dict:
    from sunkit.batch import run_measure
    from sunkit.evaluation import evaluate_run
    from sunkit.measure import MeasureConfig

    t0 = time.perf_counter()
    # a model's predicted polygons are measured with the model's defaults, the label polygons with theirs
    config = MeasureConfig.for_masks("labels" if tag == "oracle" else "model")
    views, plants = run_measure(samples_csv, out / f"measure_{tag}", masks="labels", workers=workers, progress=True,
                                config=config)
    res = {"measure_s": round(time.perf_counter() - t0, 1), "views": int(len(views)),
           "views_failed": int((views["status"] != "ok").sum()) if "status" in views else None}
    meas = data / "measurements.csv"
    truth = data / "truth.csv"
    if plant_ids is not None:  # restrict the references to the plants measured
        sub = out / "subset"
        for src, name in ((meas, "measurements.csv"), (truth, "truth.csv")):
            if src.is_file():
                df = pd.read_csv(src, dtype={"plant_id": str})
                df[df["plant_id"].isin(plant_ids)].to_csv(sub / name, index=False)
        meas, truth = sub / "measurements.csv", sub / "truth.csv"
    ev = out / f"eval_{tag}"
    evaluate_run(out / f"measure_{tag}" / "plants.csv", meas, ev, truth_csv=truth if truth.is_file() else None,
                 n_boot=0, report=False)
    res["vs_measurements"] = _mape(ev / "metrics.csv")
    if (ev / "metrics_truth.csv").is_file():
        res["vs_truth"] = _mape(ev / "metrics_truth.csv")
    return res


def _print_seg(title: str, seg: dict) -> None:
    print(title)
    for name in ("disc_surface", "disc_edge"):
        if f"mask_map50_{name}" in seg:
            print(f"  {name:13s} mask P {seg[f'mask_P_{name}']:.4f} R {seg[f'mask_R_{name}']:.4f} "
                  f"mAP50 {seg[f'mask_map50_{name}']:.4f} mAP50-95 {seg[f'mask_map_{name}']:.4f} | "
                  f"box mAP50 {seg[f'box_map50_{name}']:.4f}")


def main(argv: list[str] | None = None) -> dict:
    from sunkit.seg.predict_config import MERGE_MODES, PredictConfig

    deployed = PredictConfig()
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("data", nargs="?", default=str(ROOT / "data" / "benchmark"))
    p.add_argument("--weights", default=None, help="weights or checkpoint (default: shipped weights)")
    p.add_argument("--out", default=str(ROOT / "runs" / "eval_segmentation"))
    p.add_argument("--imgsz", type=int, default=None, help="inference size (default: from the weights)")
    p.add_argument("--conf", type=float, default=0.25, help="confidence for segment (validation uses 0.001)")
    p.add_argument("--workers", type=int, default=1, help="measurement workers")
    p.add_argument("--limit", type=int, default=None, help="first N plants only")
    p.add_argument("--no-oracle", action="store_true", help="skip the ground-truth-label measurement")
    p.add_argument("--no-e2e", action="store_true", help="segmentation metrics only")
    p.add_argument("--e2e-only", action="store_true", help="skip the segmentation metrics (segment and measure only)")
    p.add_argument("--zoom-conf", type=float, default=0.05,
                   help="first-pass threshold that places the zoom crop (sunkit.seg.predict.Predictor)")
    p.add_argument("--flip-tta", choices=("on", "off"), default="on" if deployed.flip_tta else "off",
                   help="test-time flip of the (second) pass (default: the deployed "
                        "PredictConfig.flip_tta)")
    p.add_argument("--mask-threshold", type=float, nargs="+", default=list(deployed.mask_threshold), metavar="P",
                   help="mask probability threshold, one or one per class (default: the deployed "
                        "PredictConfig.mask_threshold)")
    p.add_argument("--card", default=None, help="verify DATA against this dataset card first")
    p.add_argument("--device", default="cpu")
    p.add_argument("--threads", type=int, default=2, help="torch intra-op threads")
    p.add_argument("--zoom", choices=("auto", "on", "off"), default="auto",
                   help="two-pass prediction (default: as the weights were trained)")
    p.add_argument("--merge", choices=MERGE_MODES, default="best",
                   help="per-class mask rule of segment (PredictConfig.merge)")
    p.add_argument("--edge-weights", default=None, metavar="PT",
                   help="single-task disc-edge model for the zoom crop of side views (PredictConfig.edge_weights): a "
                        "file, 'none', or 'auto' (default: the shipped one when it exists)")
    p.add_argument("--edge-crop-scales", type=float, nargs="+", default=list(deployed.edge_crop_scales), metavar="S",
                   help="crops of the edge model as multiples of the zoom crop's side, 1 among them "
                        "(PredictConfig.edge_crop_scales)")
    p.add_argument("--refine-surface", action="store_true",
                   help="experimental: guided-filter refinement of the disc-surface masks in segment")
    p.add_argument("--refiner", default="auto", metavar="PT",
                   help="second-stage disc-edge refiner (sunkit.seg.refine): a file, 'none', or 'auto' (default: "
                        "the shipped one when it was trained on these weights)")
    p.add_argument("--refiner-threshold", type=float, default=None, metavar="P",
                   help="probability threshold of the refiner (default: the one stored in its file)")
    p.add_argument("--model-card", default=None, metavar="MD",
                   help="also write a model card from the weights and this summary (benchmarks/write_model_card.py)")
    ns = p.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")

    import torch

    from sunkit.batch import segment_samples
    from sunkit.seg.predict import load_predictor
    from sunkit.seg.val import validate, validate_predictor
    from sunkit.seg.weights import DEFAULT_WEIGHTS, load_weights

    torch.set_num_threads(ns.threads)
    data, out = Path(ns.data), Path(ns.out)
    out.mkdir(parents=True, exist_ok=True)
    if ns.card:
        from sunkit.datasets import verify_dataset

        print("card check:", verify_dataset(data, ns.card))
    weights = Path(ns.weights) if ns.weights else DEFAULT_WEIGHTS
    samples = _subset(data, out, ns.limit)
    plant_ids = None
    if ns.limit is not None:
        plant_ids = set(pd.read_csv(samples, dtype={"plant_id": str})["plant_id"])

    model, meta = load_weights(weights, device=ns.device)
    imgsz = int(ns.imgsz or meta["imgsz"])
    command = ["python", "benchmarks/eval_segmentation.py", *(argv if argv is not None else sys.argv[1:])]
    summary: dict = {"command": " ".join(command),
                     "data": str(data.resolve()), "weights": str(weights.resolve()), "imgsz": imgsz,
                     "conf": ns.conf, "merge": ns.merge, "limit": ns.limit, "refine_surface": ns.refine_surface, "variant": meta.get("variant"),
                     "weights_epochs": meta.get("epochs"), "classes": meta.get("classes")}
    summary["zoom_conf"] = ns.zoom_conf
    tta = {"flip_tta": ns.flip_tta == "on", "mask_threshold": tuple(ns.mask_threshold),
           "edge_crop_scales": tuple(ns.edge_crop_scales)}
    summary.update(tta)
    tta["refiner"] = None if ns.refiner.lower() == "none" else ns.refiner
    edge = "auto" if ns.edge_weights is None else (None if ns.edge_weights.lower() == "none" else ns.edge_weights)
    loaded_refiner = None
    if ns.refiner_threshold is not None:
        if tta["refiner"] in (None, "auto"):
            sys.exit("--refiner-threshold: needs --refiner FILE")
        from sunkit.seg.refine import load_refiner

        loaded_refiner = load_refiner(ns.refiner, device=ns.device)
        loaded_refiner.threshold = ns.refiner_threshold
        summary["refiner_threshold"] = ns.refiner_threshold
    zoom = {"auto": None, "on": True, "off": False}[ns.zoom]
    refine = (0,) if ns.refine_surface else ()
    base = PredictConfig(imgsz=imgsz, zoom=zoom, refine_classes=refine, edge_weights=edge, **tta)
    seg_pred: dict = {}
    if not ns.e2e_only:
        t0 = time.perf_counter()
        seg = validate(model, samples, split=None, imgsz=imgsz, batch=8, device=ns.device, classes=meta["classes"],
                       progress=True)
        summary["validate_s"] = round(time.perf_counter() - t0, 1)
        summary["segmentation"] = seg
        (out / "seg_metrics.json").write_text(json.dumps(seg, indent=2) + "\n")
        _print_seg(f"segmentation on {int(seg['n_images'])} images (imgsz {imgsz}):", seg)

        val_predictor = load_predictor(weights, base.replace(conf=0.001, max_det=30), device=ns.device,
                                       refiner=loaded_refiner)
        summary["zoom"] = val_predictor.config.zoom
        summary["edge_weights"] = val_predictor.config.edge_weights
        summary["refiner"] = None if val_predictor.refiner is None else val_predictor.refiner.source
        t0 = time.perf_counter()
        seg_pred, by_view = validate_predictor(val_predictor, samples, progress=True, by="view")
        summary["segmentation_predictor_by_view"] = by_view
        summary["validate_predictor_s"] = round(time.perf_counter() - t0, 1)
        summary["segmentation_predictor"] = seg_pred
        (out / "seg_metrics_predictor.json").write_text(json.dumps(seg_pred, indent=2) + "\n")
        _print_seg(f"deployed predictor (zoom {val_predictor.config.zoom}), masks at the original resolution:", seg_pred)
        for view, m in by_view.items():
            _print_seg(f"  ... {view} views only:", m)

    if not ns.no_e2e:
        predictor = load_predictor(weights, base.replace(conf=ns.conf, merge=ns.merge, zoom_conf=ns.zoom_conf),
                                   device=ns.device, refiner=loaded_refiner)
        summary["zoom"] = predictor.config.zoom
        summary["edge_weights"] = predictor.config.edge_weights
        summary["refiner"] = None if predictor.refiner is None else predictor.refiner.source
        t0 = time.perf_counter()
        seg_csv = segment_samples(samples, out / "segment", weights=weights, predictor=predictor, progress=True)
        summary["segment_s"] = round(time.perf_counter() - t0, 1)
        summary["full_res_iou"] = _full_res_iou(seg_csv, samples)
        print("mask IoU at the original resolution (predicted polygons vs GT labels):")
        for k, v in summary["full_res_iou"].items():
            print(f"  {k:20s} mean {v['mean_iou']:.4f}  min {v['min_iou']:.4f}  (n={v['n']})")
        summary["model"] = _measure_and_evaluate(seg_csv, data, out, "model", ns.workers, plant_ids)
        if not ns.no_oracle:
            summary["oracle"] = _measure_and_evaluate(samples, data, out, "oracle", ns.workers, plant_ids)

    checks = {"mask_map50_disc_surface": seg_pred.get("mask_map50_disc_surface"),
              "mask_map50_disc_edge": seg_pred.get("mask_map50_disc_edge")}
    truth = summary.get("model", {}).get("vs_truth", {})
    checks["diameter_mape"] = truth.get("diameter_mape")
    checks["thickness_mape"] = truth.get("thickness_mape")
    summary["targets"] = {
        k: {"value": v, "target": TARGETS[k],
            "met": None if v is None else (v >= TARGETS[k] if k.startswith("mask") else v <= TARGETS[k])}
        for k, v in checks.items()
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=str) + "\n")
    print("targets (issue 6):")
    for k, v in summary["targets"].items():
        val = "n/a" if v["value"] is None else f"{v['value']:.4f}"
        print(f"  {k:24s} {val:>8s}  target {'>=' if k.startswith('mask') else '<='} {v['target']}  met={v['met']}")
    for tag in ("model", "oracle"):
        if tag in summary:
            for ref in ("vs_truth", "vs_measurements"):
                if ref in summary[tag]:
                    r = summary[tag][ref]
                    print(f"  {tag:6s} {ref:15s} diameter MAPE {r.get('diameter_mape', float('nan')):.3f} % "
                          f"(n={r.get('diameter_n')}), thickness MAPE {r.get('thickness_mape', float('nan')):.3f} % "
                          f"(n={r.get('thickness_n')})")
    print(f"wrote {out / 'summary.json'}")
    if ns.model_card:
        sys.path.insert(0, str(Path(__file__).resolve().parent))
        from write_model_card import build_card

        Path(ns.model_card).write_text(build_card(weights.resolve(), json.loads((out / "summary.json").read_text())))
        print(f"wrote {ns.model_card}")
    return summary


if __name__ == "__main__":
    sys.exit(0 if main() else 1)
