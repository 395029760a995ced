"""Accuracy of sunkit.measure on a dataset folder with label masks, with a step-by-step ablation.

Usage::

    .venv/bin/python benchmarks/accuracy_measure.py data/benchmark [--ablation] [--polygons]
        [--out runs/accuracy] [--limit N]

Reads ``samples.csv`` and ``truth.csv`` (exact generated values; ``measurements.csv`` is used when
there is no truth), measures every capture from its label masks (``sunkit.io.read_labels`` +
``rasterize_labels``; with ``--polygons`` the label polygons are passed too), fuses the views per
plant and prints MAPE, R^2, MAE and bias for diameter and thickness overall and per interval
(diameter < 170, 170-220, > 220 mm; thickness < 28, 28-40, > 40 mm). ``--ablation`` starts from
the plain pipeline of issue 4 and adds one step at a time, printing how each moves the error.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from sunkit.io import rasterize_labels, read_capture, read_labels, read_samples
from sunkit.measure import MeasureConfig, fuse_plant, measure_view, measure_view_plain

DIAMETER_EDGES = (170.0, 220.0)
THICKNESS_EDGES = (28.0, 40.0)


def r2(y: np.ndarray, yhat: np.ndarray) -> float:
    y, yhat = np.asarray(y, float), np.asarray(yhat, float)
    if len(y) < 2:
        return float("nan")
    ss = np.sum((y - y.mean()) ** 2)
    return float(1.0 - np.sum((y - yhat) ** 2) / ss) if ss > 0 else float("nan")


def metrics(y: np.ndarray, yhat: np.ndarray) -> dict:
    ok = np.isfinite(y) & np.isfinite(yhat)
    y, yhat = y[ok], yhat[ok]
    e = yhat - y
    return dict(
        n=int(len(y)),
        mape=float(np.mean(np.abs(e) / y) * 100) if len(y) else float("nan"),
        r2=r2(y, yhat),
        mae=float(np.mean(np.abs(e))) if len(y) else float("nan"),
        bias=float(np.mean(e)) if len(y) else float("nan"),
    )


def interval_table(trait: str, y: np.ndarray, yhat: np.ndarray, edges: tuple[float, float]) -> list[dict]:
    lo, hi = edges
    rows = [dict(trait=trait, interval="overall", **metrics(y, yhat))]
    for name, sel in ((f"<{lo:g}", y < lo), (f"{lo:g}-{hi:g}", (y >= lo) & (y <= hi)), (f">{hi:g}", y > hi)):
        rows.append(dict(trait=trait, interval=name, **metrics(y[sel], yhat[sel])))
    return rows


@dataclass
class Sample:
    plant_id: str
    view: str
    capture: object
    masks: np.ndarray
    instances: list


def load_samples(folder: Path, limit: int | None = None) -> tuple[list[Sample], pd.DataFrame]:
    df = read_samples(folder / "samples.csv")
    truth_path = folder / "truth.csv"
    if truth_path.is_file():
        truth = pd.read_csv(truth_path, dtype={"plant_id": str})[["plant_id", "diameter_mm", "thickness_mm"]]
    else:
        from sunkit.io import read_measurements

        truth = read_measurements(folder / "measurements.csv")[["plant_id", "diameter_mm", "thickness_mm"]]
    if limit:
        keep = sorted(df.plant_id.unique())[:limit]
        df = df[df.plant_id.isin(keep)]
    out = []
    for row in df.itertuples():
        cap = read_capture(row.color, row.depth, row.intrinsics, plant_id=row.plant_id, view=row.view)
        inst = read_labels(row.labels) if row.labels else []
        h, w = cap.depth.shape
        out.append(Sample(row.plant_id, row.view, cap, rasterize_labels(inst, h, w), inst))
    return out, truth


def run(samples: list[Sample], truth: pd.DataFrame, *, config: MeasureConfig | None, plain: bool = False,
        polygons: bool = False, fuse: str = "mean") -> tuple[pd.DataFrame, pd.DataFrame, float]:
    views, t0 = [], time.perf_counter()
    for s in samples:
        if plain:
            vm = measure_view_plain(s.capture, s.masks, view=s.view)
        else:
            vm = measure_view(s.capture, s.masks, view=s.view, config=config,
                              polygons=s.instances if polygons else None)
        views.append(vm)
    dt = time.perf_counter() - t0
    by_plant: dict[str, list] = {}
    for v in views:
        by_plant.setdefault(v.plant_id, []).append(v)
    plants = pd.DataFrame([fuse_plant(v, fuse=fuse).to_dict() for v in by_plant.values()])
    plants = plants.merge(truth, on="plant_id", suffixes=("", "_true"))
    return pd.DataFrame([v.to_dict() for v in views]), plants, dt


def summarize(plants: pd.DataFrame) -> dict:
    d = metrics(plants.diameter_mm_true.to_numpy(), plants.diameter_mm.to_numpy())
    df_ = metrics(plants.diameter_mm_true.to_numpy(), plants.diameter_front_mm.to_numpy())
    ds = metrics(plants.diameter_mm_true.to_numpy(), plants.diameter_side_mm.to_numpy())
    t = metrics(plants.thickness_mm_true.to_numpy(), plants.thickness_mm.to_numpy())
    y = plants.thickness_mm_true.to_numpy()
    yh = plants.thickness_mm.to_numpy()
    lo, hi = THICKNESS_EDGES
    r2s = [metrics(y[sel], yh[sel])["r2"] for sel in (y < lo, (y >= lo) & (y <= hi), y > hi)]
    return dict(
        d_mape=d["mape"], d_r2=d["r2"], d_front_mape=df_["mape"], d_side_mape=ds["mape"], t_mape=t["mape"],
        t_r2=t["r2"], t_min_interval_r2=float(np.nanmin(r2s)) if np.any(np.isfinite(r2s)) else float("nan"),
        t_n=t["n"],
        n_failed=int(plants.n_views.lt(2).sum()),
    )


ABLATION = [
    ("plain: 2 px erosion, SOR, PCA, hull diameter, 1-99 % extent", None),
    ("organised outlier test + robust quadric disc; outer measured points, hull", dict(
        boundary="points", diameter_method="hull", axis="pca", thickness_method="extent",
        side_diameter_method="extent")),
    ("+ sub-pixel mask contour on the fitted surface (ray intersection)", dict(
        diameter_method="hull", axis="pca", thickness_method="extent", side_diameter_method="extent")),
    ("+ outer-ellipse diameter (petal dents ignored)", dict(
        axis="pca", thickness_method="extent", side_diameter_method="extent")),
    ("+ head axis from a cylinder fit of the band (1-99 % extent)", dict(
        axis="band", band_model="cylinder", axis_refine_iters=0, thickness_method="extent",
        side_diameter_method="radius")),
    ("+ per-sector thickness between the band's outline curves", dict(
        axis="band", band_model="cylinder", axis_refine_iters=0, thickness_method="sectors",
        side_diameter_method="radius")),
    ("+ two-envelope planes of the outline (occlusion-robust)", dict(
        axis="band", band_model="cylinder", axis_refine_iters=0, side_diameter_method="radius")),
    ("+ cone band model (taper)", dict(axis="band", axis_refine_iters=0, side_diameter_method="radius")),
    ("+ axis corrected until the outline curves are planar", dict(axis="band", side_diameter_method="radius")),
    ("+ disc-surface normal as axis when visible (auto)", dict(side_diameter_method="radius")),
    ("+ side diameter from the silhouette angle", dict(band_radius_refit_ratio=1.5, min_curve_points=0)),
    ("+ silhouette-radius refit from 1.2x, kept when its outline is more planar", dict(min_curve_points=0)),
    ("+ thickness withheld when a boundary curve is hidden (class defaults)", dict()),
    ("+ disc normal from the scattered depth of a grazing disc (label-mask defaults)", dict(disc_axis_sparse=True)),
]
"""Each row's MeasureConfig: the class defaults with the row's changes (``None``: the plain pipeline);
the last row is ``MeasureConfig.for_masks("labels")``, what the main run measures with."""


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("folder", type=Path)
    ap.add_argument("--ablation", action="store_true")
    ap.add_argument("--polygons", action="store_true", help="pass the label polygons to measure_view")
    ap.add_argument("--limit", type=int, default=None, help="first N plants only")
    ap.add_argument("--fuse", default="mean", choices=("mean", "max", "front"))
    ap.add_argument("--config", default=None, help="JSON dict of MeasureConfig overrides")
    ap.add_argument("--out", type=Path, default=None, help="write views/plants/metrics CSVs here")
    args = ap.parse_args(argv)
    samples, truth = load_samples(args.folder, args.limit)
    overrides = json.loads(args.config) if args.config else {}
    cfg = MeasureConfig.for_masks("labels", **overrides)
    views, plants, dt = run(samples, truth, config=cfg, polygons=args.polygons, fuse=args.fuse)
    rows = interval_table("diameter", plants.diameter_mm_true.to_numpy(), plants.diameter_mm.to_numpy(),
                          DIAMETER_EDGES)
    rows += interval_table("diameter_front", plants.diameter_mm_true.to_numpy(),
                           plants.diameter_front_mm.to_numpy(), DIAMETER_EDGES)
    rows += interval_table("diameter_side", plants.diameter_mm_true.to_numpy(),
                           plants.diameter_side_mm.to_numpy(), DIAMETER_EDGES)
    rows += interval_table("thickness", plants.thickness_mm_true.to_numpy(), plants.thickness_mm.to_numpy(),
                           THICKNESS_EDGES)
    table = pd.DataFrame(rows)
    pd.set_option("display.width", 160)
    print(f"{args.folder}: {len(samples)} captures, {plants.shape[0]} plants, "
          f"{(views.status != 'ok').sum()} failed views, {1000 * dt / max(len(samples), 1):.1f} ms/capture")
    print(table.to_string(index=False, float_format=lambda x: f"{x:.3f}"))
    if args.out:
        args.out.mkdir(parents=True, exist_ok=True)
        views.to_csv(args.out / "views.csv", index=False)
        plants.to_csv(args.out / "plants.csv", index=False)
        table.to_csv(args.out / "metrics.csv", index=False)
    if args.ablation:
        print("\nablation (each row adds one step to the row above; fused diameter with --fuse "
              f"{args.fuse}):")
        abl = []
        for name, over in ABLATION:
            if over is None:
                _, p, _ = run(samples, truth, config=None, plain=True, fuse=args.fuse)
            else:
                _, p, _ = run(samples, truth, config=MeasureConfig(**{**overrides, **over}),
                              polygons=args.polygons, fuse=args.fuse)
            abl.append(dict(step=name, **summarize(p)))
        print(pd.DataFrame(abl).to_string(index=False, float_format=lambda x: f"{x:.3f}"))
        if args.out:
            pd.DataFrame(abl).to_csv(args.out / "ablation.csv", index=False)
    return 0


if __name__ == "__main__":
    sys.exit(main())
