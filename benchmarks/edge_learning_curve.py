"""Learning curve of the single-task disc-edge model: data versus fit, measured on side views.

Usage::

    .venv/bin/python benchmarks/edge_learning_curve.py curve [--crops data/edge_crops/train_s5000]
        [--sizes 1000 5000 20000] [--runs runs] [--recipe benchmarks/recipes/edge.learning_curve.train.yaml]
    .venv/bin/python benchmarks/edge_learning_curve.py data [--root data/lc_eval]
    .venv/bin/python benchmarks/edge_learning_curve.py eval DATA --out DIR [--edge PT] [--threads 1]
    .venv/bin/python benchmarks/edge_learning_curve.py table RUN_DIR [RUN_DIR ...] [--csv OUT]

``curve`` is the whole curve in one command, each step skipped when its output exists (so a killed
run goes on where it stopped): the evaluation sets (``data``), then for each size N the first N
crops of the crop set (render them first: ``sunkit synth-crops``), the recipe trained on them
(``RUNS/lc_N``, resumed from ``last.pt``), its export ``RUNS/lc_N/edge.pt``, and ``eval`` on both
sets (``RUNS/lc_eval/{tune,train}_N``); the main model's own edge is scored once
(``{tune,train}_none``); the table goes to ``RUNS/lc_eval/learning_curve.csv``.

``data`` writes the two evaluation sets (``sunkit synth``): ``tune_s777`` (120 plants of seed 777,
the generated part of the tuning set, never trained on) and ``train_s5000`` (the first 80 plants of
seed 5000, the seed the edge crops are rendered from: their side views are training scenes of every
point of the curve whose crop set holds them, ``sunkit.synth.crops.keep_plant``).

``eval`` segments the side views of DATA with the deployed predictor (two passes, flip, thresholds
0.5 / 0.6), with its disc edge from the edge model ``--edge`` (``PredictConfig.edge_weights``; without
it, the main model's own edge), measures them from the predicted labels (``sunkit measure --masks
labels``) and compares the rim thickness with the generator's truth. It writes ``summary.json``:
thickness MAPE, R² and bias over the plants that get a thickness, their count, and the mean
full-resolution IoU of the side-view disc-edge mask against the labels (and the share at IoU >= 0.5).
With ``--kept-only CROPS`` only the plants that the crop set ``CROPS`` (a ``sunkit synth-crops``
folder) keeps are scored: training scenes.

``rescore`` recomputes an eval folder's ``summary.json`` from its measurements. ``table`` joins the summaries of several runs into one table (markdown on stdout, CSV with ``--csv``).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]


def _data(root: Path) -> None:
    from sunkit.synth import generate_dataset

    generate_dataset(root / "tune_s777", n_plants=120, seed=777, progress=False)
    generate_dataset(root / "train_s5000", n_plants=80, seed=5000, progress=False)


def _edge_iou(seg_csv: Path) -> pd.DataFrame:
    from sunkit.io import rasterize_labels, read_capture, read_labels, read_samples

    pred = read_samples(seg_csv)
    rows = []
    for r in pred.itertuples(index=False):
        h, w = read_capture(r.color, r.depth, r.intrinsics).shape
        gt = rasterize_labels(read_labels(r.gt_labels), h, w)[1]
        pm = rasterize_labels(read_labels(r.labels), h, w)[1] if r.labels else np.zeros_like(gt)
        union = np.logical_or(pm, gt).sum()
        rows.append({"plant_id": r.plant_id, "edge_iou": float(np.logical_and(pm, gt).sum() / union) if union else np.nan})
    return pd.DataFrame(rows)


def _eval(data: Path, out: Path, edge: Path | None, threads: int, kept_only: Path | None) -> dict:
    import torch

    from sunkit.batch import run_measure, segment_samples
    from sunkit.io import read_samples, write_samples
    from sunkit.seg.predict_config import PredictConfig

    torch.set_num_threads(threads)
    out.mkdir(parents=True, exist_ok=True)
    df = read_samples(data / "samples.csv")
    df = df[df["view"] == "side"].copy()
    truth = pd.read_csv(data / "truth.csv")
    if kept_only is not None:
        from sunkit.synth.crops import CropSpec, keep_plant

        raw = json.loads((kept_only / "crop_spec.json").read_text())
        spec = CropSpec(**{**raw, "margin": tuple(raw["margin"])})
        kept = {f"p{i + 1:04d}" for i in range(len(truth)) if keep_plant(spec, i)}
        df = df[df["plant_id"].isin(kept)]
    df["gt_labels"] = df["labels"]
    write_samples(df.drop(columns="row"), out / "side.csv")
    t0 = time.perf_counter()
    config = PredictConfig(edge_weights=str(edge) if edge else None)
    seg_csv = segment_samples(out / "side.csv", out / "segment", config=config, progress=False)
    seg_s = time.perf_counter() - t0
    iou = _edge_iou(seg_csv)
    iou.to_csv(out / "edge_iou.csv", index=False)
    run_measure(seg_csv, out / "measure", masks="labels", progress=False)
    summary = _score(data, out, edge, len(df))
    summary["segment_s"] = round(seg_s, 1)
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    return summary


def _score(data: Path, out: Path, edge: Path | None, side_views: int) -> dict:
    """The summary of an eval folder (its ``measure/plants.csv`` and ``edge_iou.csv``) against the truth."""
    plants = pd.read_csv(out / "measure" / "plants.csv")
    truth = pd.read_csv(data / "truth.csv")
    iou = pd.read_csv(out / "edge_iou.csv")
    m = plants[["plant_id", "thickness_mm"]].merge(
        truth[["plant_id", "thickness_mm"]].rename(columns={"thickness_mm": "true_mm"}), on="plant_id")
    ok = m.dropna(subset=["thickness_mm"])
    err = ok["thickness_mm"] - ok["true_mm"]
    ape = err.abs() / ok["true_mm"] * 100
    thin = ok["true_mm"] < 28.0
    return {
        "data": str(data), "edge": str(edge) if edge else "main model's own edge", "side_views": int(side_views),
        "plants_with_thickness": int(len(ok)),
        "thickness_mape": round(float(ape.mean()), 3),
        "thickness_mae_mm": round(float(err.abs().mean()), 3),
        "thickness_r2": round(float(1 - (err ** 2).sum() / ((ok["true_mm"] - ok["true_mm"].mean()) ** 2).sum()), 4),
        "thickness_bias_mm": round(float(err.mean()), 3),
        "thin_mape": round(float(ape[thin].mean()), 3), "thin_n": int(thin.sum()),
        "thick_mape": round(float(ape[~thin].mean()), 3), "thick_n": int((~thin).sum()),
        "edge_iou_mean": round(float(iou["edge_iou"].mean()), 4),
        "share_iou50": round(float((iou["edge_iou"] >= 0.5).mean()), 4),
    }


def _curve(crops: Path, sizes: list[int], runs: Path, recipe: Path, root: Path, threads: int) -> pd.DataFrame:
    from sunkit.io import read_samples, write_samples
    from sunkit.seg.train import train
    from sunkit.seg.train_config import TrainConfig
    from sunkit.seg.weights import export_weights

    if not (root / "tune_s777" / "samples.csv").is_file() or not (root / "train_s5000" / "samples.csv").is_file():
        _data(root)
    sets = {"tune": (root / "tune_s777", None), "train": (root / "train_s5000", crops)}
    evals = runs / "lc_eval"
    done = []
    for name, (data, kept) in sets.items():
        if not (evals / f"{name}_none" / "summary.json").is_file():
            _eval(data, evals / f"{name}_none", None, threads, kept)
        done.append(evals / f"{name}_none")
    stream = read_samples(crops / "samples.csv").drop(columns="row")
    for n in sizes:
        if len(stream) < n:
            print(f"{crops}: {len(stream)} crops, fewer than {n}: render them first (sunkit synth-crops)")
            continue
        subset = crops.parent / f"lc_{n}" / "samples.csv"
        if not subset.is_file():
            subset.parent.mkdir(parents=True, exist_ok=True)
            write_samples(stream.iloc[:n], subset)
        run, weights = runs / f"lc_{n}", runs / f"lc_{n}" / "edge.pt"
        if not weights.is_file():
            cfg = TrainConfig.from_yaml(recipe).replace(data=str(subset), out=str(run),
                                                        resume=(run / "last.pt").is_file())
            train(cfg)
            export_weights(run / "last.pt", weights)
        for name, (data, kept) in sets.items():
            if not (evals / f"{name}_{n}" / "summary.json").is_file():
                _eval(data, evals / f"{name}_{n}", weights, threads, kept)
            done.append(evals / f"{name}_{n}")
    table = pd.DataFrame([{"run": r.name, **json.loads((r / "summary.json").read_text())} for r in done])
    table.to_csv(evals / "learning_curve.csv", index=False)
    return table


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    c = sub.add_parser("curve")
    c.add_argument("--crops", type=Path, default=ROOT / "data" / "edge_crops" / "train_s5000")
    c.add_argument("--sizes", type=int, nargs="+", default=[1000, 5000, 20000])
    c.add_argument("--runs", type=Path, default=ROOT / "runs")
    c.add_argument("--recipe", type=Path, default=ROOT / "benchmarks" / "recipes" / "edge.learning_curve.train.yaml")
    c.add_argument("--root", type=Path, default=ROOT / "data" / "lc_eval")
    c.add_argument("--threads", type=int, default=1)
    d = sub.add_parser("data")
    d.add_argument("--root", type=Path, default=ROOT / "data" / "lc_eval")
    e = sub.add_parser("eval")
    e.add_argument("data", type=Path)
    e.add_argument("--out", type=Path, required=True)
    e.add_argument("--edge", type=Path)
    e.add_argument("--threads", type=int, default=1)
    e.add_argument("--kept-only", type=Path, metavar="CROPS")
    r = sub.add_parser("rescore", help="recompute summary.json of an eval folder (no segmentation)")
    r.add_argument("data", type=Path)
    r.add_argument("--out", type=Path, required=True)
    r.add_argument("--edge", type=Path)
    t = sub.add_parser("table")
    t.add_argument("runs", type=Path, nargs="+")
    t.add_argument("--csv", type=Path)
    ns = p.parse_args(argv)
    if ns.cmd == "curve":
        print(_curve(ns.crops, ns.sizes, ns.runs, ns.recipe, ns.root, ns.threads).drop(columns=["data", "edge"])
              .to_string(index=False))
    elif ns.cmd == "data":
        _data(ns.root)
    elif ns.cmd == "eval":
        print(json.dumps(_eval(ns.data, ns.out, ns.edge, ns.threads, ns.kept_only)))
    elif ns.cmd == "rescore":
        old = json.loads((ns.out / "summary.json").read_text())
        summary = {**_score(ns.data, ns.out, ns.edge, old["side_views"]), "segment_s": old.get("segment_s")}
        (ns.out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
        print(json.dumps(summary))
    else:
        rows = [{"run": r.name, **json.loads((r / "summary.json").read_text())} for r in ns.runs]
        table = pd.DataFrame(rows)
        if ns.csv:
            table.to_csv(ns.csv, index=False)
        print(table.drop(columns=["data", "edge"]).to_string(index=False))
    return 0


if __name__ == "__main__":
    sys.exit(main())
