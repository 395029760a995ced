"""Field scenes: the measurement against truth, per target rule and mask source (``benchmarks/field.md``).

Usage::

    .venv/bin/python benchmarks/eval_field.py DATA --out DIR [--masks model labels] [--targets top central]
        [--threads 1] [--edge-weights PT] [--weights PT] [--config YAML] [--samples CSV] [--[no-]centre-look] [--centre-look-deg DEG] [--[no-]join-same-head] [--[no-]rechoose-ambiguous] [--[no-]rechoose-ambiguous-side] [--[no-]resolve-indistinct] [--edge-crop-scales S ...] [--edge-crop-fusion F] [--[no-]edge-crop-flip] [--zoom-margin-variants M ...] [--[no-]edge-with-main]

For each mask source and (with model masks) each ``PredictConfig.target``, runs ``sunkit measure
DATA/samples.csv --masks M [--target T] --out DIR/M_T`` and scores ``plants.csv`` against
``DATA/truth.csv``: diameter MAPE and R² over the plants with a diameter, thickness MAPE over the
plants with a thickness, their coverage (share of plants), and the plants whose diameter is off by
more than 15 % with no flag at all (``diameter_off_15pct_unflagged``) and with no flag that concerns
the diameter (``diameter_off_15pct_unexplained``: none of the fusion's own flags and none of the
flags of the view the diameter came from). Writes ``DIR/summary.json`` and prints a markdown table.
``--config`` passes ``MeasureConfig`` settings to ``sunkit measure``; ``--samples`` measures another
manifest of the same plants (e.g. a ``sunkit segment`` folder's ``samples.csv`` with ``--masks
labels``: the model's predicted polygons, as ``eval_segmentation.py`` measures them).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]


def _concerns_diameter(flags: str, source: str) -> bool:
    """Whether a plant's ``flags`` hold one that concerns its diameter: one of the fusion's own
    (no view prefix) or one of the view the diameter came from (``diameter_source``; both views for
    ``mean``)."""
    views = ("front", "side") if source == "mean" else (source,)
    return any(":" not in f or f.split(":", 1)[0] in views for f in flags.split(";") if f)


def score(plants_csv: Path | pd.DataFrame, truth_csv: Path) -> dict:
    """Agreement of one run's plants (``plants.csv`` or its table) with the truth (module docstring)."""
    plants = plants_csv if isinstance(plants_csv, pd.DataFrame) else pd.read_csv(plants_csv, dtype={"plant_id": str})
    truth = pd.read_csv(truth_csv, dtype={"plant_id": str})
    m = truth[["plant_id", "diameter_mm", "thickness_mm"]].merge(
        plants, on="plant_id", how="left", suffixes=("_true", ""))
    out: dict = {"plants": len(truth)}
    for trait in ("diameter", "thickness"):
        ok = m[f"{trait}_mm"].notna()
        err = (m.loc[ok, f"{trait}_mm"] - m.loc[ok, f"{trait}_mm_true"]) / m.loc[ok, f"{trait}_mm_true"]
        t, p = m.loc[ok, f"{trait}_mm_true"].to_numpy(), m.loc[ok, f"{trait}_mm"].to_numpy()
        r2 = 1 - np.sum((p - t) ** 2) / np.sum((t - t.mean()) ** 2) if ok.sum() > 2 else float("nan")
        out[f"{trait}_mape"] = round(float(100 * err.abs().mean()), 3) if ok.any() else float("nan")
        out[f"{trait}_r2"] = round(float(r2), 4)
        out[f"{trait}_coverage"] = round(float(ok.mean()), 3)
        if trait == "diameter":
            flags = m.loc[ok, "flags"].fillna("").astype(str)
            far = err.abs() > 0.15
            out["diameter_off_15pct"] = int(far.sum())
            out["diameter_off_15pct_unflagged"] = int((far & (flags == "")).sum())
            sources = m.loc[ok, "diameter_source"].fillna("") if "diameter_source" in m else pd.Series("", flags.index)
            explained = [_concerns_diameter(f, s) for f, s in zip(flags, sources, strict=True)]
            out["diameter_off_15pct_unexplained"] = int((far & ~np.array(explained, dtype=bool)).sum())
            out["diameter_worst_pct"] = round(float(100 * err.abs().max()), 1) if ok.any() else float("nan")
    return out


def score_pooled(runs: list[tuple[pd.DataFrame, Path]]) -> dict:
    """:func:`score` of several runs' plants together: ``(plants table, truth_csv)`` pairs, each
    run's plant ids kept apart by its position."""
    plants, truths = [], []
    for i, (p, truth_csv) in enumerate(runs):
        t = pd.read_csv(truth_csv, dtype={"plant_id": str})
        plants.append(p.assign(plant_id=f"{i}:" + p["plant_id"].astype(str)))
        truths.append(t.assign(plant_id=f"{i}:" + t["plant_id"]))
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "truth.csv"
        pd.concat(truths).to_csv(path, index=False)
        return score(pd.concat(plants), path)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("data", type=Path)
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--masks", nargs="+", default=["model"], choices=["model", "labels"])
    p.add_argument("--targets", nargs="+", default=["top", "central"], choices=["top", "central"])
    p.add_argument("--threads", default="1")
    p.add_argument("--edge-weights", default=None, help="single-task edge model (default: the shipped one)")
    p.add_argument("--weights", default=None, help="main model (default: the shipped one)")
    p.add_argument("--config", type=Path, default=None, help="MeasureConfig settings (YAML/JSON) for sunkit measure")
    p.add_argument("--samples", type=Path, default=None, help="manifest to measure (default: DATA/samples.csv)")
    p.add_argument("--centre-look", action=argparse.BooleanOptionalAction, default=None,
                   help="PredictConfig.centre_look (model masks; default: the predictor's)")
    p.add_argument("--rechoose-ambiguous", action=argparse.BooleanOptionalAction, default=None,
                   help="PredictConfig.rechoose_ambiguous (model masks; default: the predictor's)")
    p.add_argument("--rechoose-ambiguous-side", action=argparse.BooleanOptionalAction, default=None,
                   help="PredictConfig.rechoose_ambiguous_side (model masks; default: the predictor's)")
    p.add_argument("--resolve-indistinct", action=argparse.BooleanOptionalAction, default=None,
                   help="PredictConfig.resolve_indistinct (model masks; default: the predictor's)")
    p.add_argument("--edge-crop-scales", nargs="+", default=None, metavar="S",
                   help="PredictConfig.edge_crop_scales (model masks; default: the predictor's)")
    p.add_argument("--edge-crop-fusion", default=None, help="PredictConfig.edge_crop_fusion (model masks)")
    p.add_argument("--edge-crop-flip", action=argparse.BooleanOptionalAction, default=None,
                   help="PredictConfig.edge_crop_flip (model masks; default: the predictor's)")
    p.add_argument("--zoom-margin-variants", nargs="+", default=None, metavar="M",
                   help="PredictConfig.zoom_margin_variants (model masks; default: none)")
    p.add_argument("--edge-with-main", action=argparse.BooleanOptionalAction, default=None,
                   help="PredictConfig.edge_with_main (model masks; default: the predictor's)")
    p.add_argument("--centre-look-deg", type=float, default=None,
                   help="PredictConfig.centre_look_deg (model masks; default: the predictor's)")
    p.add_argument("--join-same-head", action=argparse.BooleanOptionalAction, default=None,
                   help="PredictConfig.join_same_head (model masks; default: the predictor's)")
    ns = p.parse_args(argv)
    summary = {}
    for masks in ns.masks:
        for target in ns.targets if masks == "model" else ["-"]:
            name = f"{masks}_{target}" if masks == "model" else masks
            run = ns.out / name
            if not (run / "plants.csv").is_file():
                samples = ns.samples if ns.samples is not None else ns.data / "samples.csv"
                cmd = [sys.executable, "-m", "sunkit.cli", "measure", str(samples), "--masks", masks,
                       "--out", str(run), "--threads", ns.threads, "--no-report", "--quiet"]
                cmd += ["--config", str(ns.config)] if ns.config is not None else []
                if masks == "model":
                    cmd += ["--target", target] + (["--edge-weights", ns.edge_weights] if ns.edge_weights else [])
                    cmd += ["--weights", ns.weights] if ns.weights else []
                    for flag, on in (("centre-look", ns.centre_look), ("join-same-head", ns.join_same_head),
                                     ("rechoose-ambiguous", ns.rechoose_ambiguous),
                                     ("rechoose-ambiguous-side", ns.rechoose_ambiguous_side),
                                     ("resolve-indistinct", ns.resolve_indistinct),
                                     ("edge-with-main", ns.edge_with_main)):
                        cmd += [] if on is None else [f"--{flag}" if on else f"--no-{flag}"]
                    cmd += [] if ns.centre_look_deg is None else ["--centre-look-deg", str(ns.centre_look_deg)]
                    for scale in ns.edge_crop_scales or []:
                        cmd += ["--edge-crop-scales", scale]
                    cmd += [] if ns.edge_crop_fusion is None else ["--edge-crop-fusion", ns.edge_crop_fusion]
                    for margin in ns.zoom_margin_variants or []:
                        cmd += ["--zoom-margin-variants", margin]
                    cmd += [] if ns.edge_crop_flip is None else [
                        "--edge-crop-flip" if ns.edge_crop_flip else "--no-edge-crop-flip"]
                subprocess.run(cmd, check=False, cwd=ROOT)
            summary[name] = score(run / "plants.csv", ns.data / "truth.csv")
    ns.out.mkdir(parents=True, exist_ok=True)
    (ns.out / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
    cols = ["diameter_mape", "diameter_r2", "diameter_coverage", "thickness_mape", "thickness_coverage",
            "diameter_off_15pct", "diameter_off_15pct_unflagged", "diameter_off_15pct_unexplained", "diameter_worst_pct"]
    print("| run | " + " | ".join(cols) + " |")
    print("|---" * (len(cols) + 1) + "|")
    for name, s in summary.items():
        print(f"| {name} | " + " | ".join(str(s[c]) for c in cols) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
