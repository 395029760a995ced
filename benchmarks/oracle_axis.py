"""How much of a model's thickness error is its head axis: side views measured from a model's
masks twice, with the axis the measurement finds and with the label masks' axis (an oracle).

Usage::

    .venv/bin/python benchmarks/oracle_axis.py DATA SEGMENT LABEL_RUN [--limit N] [--out CSV]

``DATA`` is a synthetic set (``samples.csv``, ``truth.csv``), ``SEGMENT`` a ``sunkit segment``
folder of its captures (the model's polygons, ``<plant>_side_color.txt``; e.g. the ``segment/``
of ``eval_segmentation.py``), ``LABEL_RUN`` a ``sunkit measure --masks labels`` run of ``DATA``
(its ``geometry/`` gives each side view's head axis). Both measurements use
``MeasureConfig.for_masks("model")``; the oracle keeps the label axis fixed (the band refitted
around it). Prints the thickness MAPE vs truth of each over the side views where both give one
(``benchmarks/segmentation.md``, "What the band's error is not").
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd


def label_axes(label_run: Path) -> dict[str, np.ndarray]:
    """Head axis (unit, camera frame) of each side view of a label-mask run, by plant."""
    out = {}
    for f in sorted((label_run / "geometry").glob("*.json")):
        j = json.loads(f.read_text())
        g = j.get("geometry") or {}
        if j["record"]["view"] == "side" and g.get("head_axis") is not None:
            out[str(j["record"]["plant_id"])] = np.asarray(g["head_axis"], dtype=np.float64)
    return out


def side_views(data: Path, limit: int | None = None) -> tuple[pd.Series, pd.DataFrame]:
    """The truth's rim thickness (mm) by plant and the side-view rows of ``data/samples.csv`` (the
    first ``limit`` of them when given)."""
    from sunkit.io import read_samples

    truth = pd.read_csv(data / "truth.csv", dtype={"plant_id": str}).set_index("plant_id")["thickness_mm"]
    rows = read_samples(data / "samples.csv")
    rows = rows[rows["view"] == "side"]
    return truth, rows.head(limit) if limit else rows


def fixed_axis_search(own_search, state: dict):
    """A stand-in for ``sunkit.measure.side._search_band`` that refits the band found by
    ``own_search`` around the axis ``state["axis"]`` (unit, camera frame; its sign follows the band's)."""
    from sunkit.cloud.cylinder import fit_cylinder

    def search(run, pts, cen, tol):
        band, rays, source, withhold = own_search(run, pts, cen, tol)
        a = state["axis"] if float(state["axis"] @ band.axis) >= 0 else -state["axis"]
        return fit_cylinder(pts, axis=a, taper=run.cfg.band_model == "cone"), rays, source, withhold

    return search


def view_pair_parser(description: str, out_help: str) -> argparse.ArgumentParser:
    """The arguments of a diagnostic that measures a model's side views beside the label run's:
    ``DATA SEGMENT LABEL_RUN [--limit N] [--out CSV]``."""
    ap = argparse.ArgumentParser(description=description, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("data", type=Path)
    ap.add_argument("segment", type=Path)
    ap.add_argument("label_run", type=Path)
    ap.add_argument("--limit", type=int, default=None, help="first N side views only")
    ap.add_argument("--out", type=Path, default=None, help=out_help)
    return ap


def main(argv: list[str] | None = None) -> int:
    ns = view_pair_parser(__doc__, "per-view errors (CSV)").parse_args(argv)

    import sunkit.measure.side as side
    from sunkit.io.capture import read_capture
    from sunkit.io.labels import rasterize_labels, read_labels
    from sunkit.measure import MeasureConfig, measure_view

    axes = label_axes(ns.label_run)
    truth, rows = side_views(ns.data, ns.limit)
    cfg = MeasureConfig.for_masks("model")
    own_search = side._search_band
    fixed: dict[str, np.ndarray] = {}
    oracle_search = fixed_axis_search(own_search, fixed)

    res = []
    try:
        for _, row in rows.iterrows():
            pid = str(row["plant_id"])
            poly = ns.segment / f"{pid}_side_color.txt"
            if pid not in axes or not poly.is_file():
                continue
            cap = read_capture(row["color"], row["depth"], row["intrinsics"])
            h, w = cap.depth.shape
            polys = read_labels(poly)
            masks = rasterize_labels(polys, h, w)
            side._search_band = own_search
            own = measure_view(cap, masks, view="side", config=cfg, polygons=polys)
            fixed["axis"] = axes[pid]
            side._search_band = oracle_search
            orc = measure_view(cap, masks, view="side", config=cfg, polygons=polys)
            tr = float(truth.loc[pid])
            res.append({"plant_id": pid, "own_pct": 100 * (own.thickness_mm / tr - 1),
                        "oracle_axis_pct": 100 * (orc.thickness_mm / tr - 1)})
    finally:
        side._search_band = own_search
    df = pd.DataFrame(res)
    both = df.dropna()
    if ns.out:
        df.to_csv(ns.out, index=False)
    print(json.dumps({"side_views": len(df), "with_both": len(both),
                      "thickness_mape_own_axis": round(float(both["own_pct"].abs().mean()), 2),
                      "thickness_mape_label_axis": round(float(both["oracle_axis_pct"].abs().mean()), 2),
                      "median_abs_own": round(float(both["own_pct"].abs().median()), 2),
                      "median_abs_label_axis": round(float(both["oracle_axis_pct"].abs().median()), 2)}))
    return 0 if len(both) else 1


if __name__ == "__main__":
    sys.exit(main())
