"""Coverage of the uncertainty budget's constants on a labelled synthetic set (the tuning study).

Measures the set once from its label masks with every budget constant at 1 (``MeasureConfig.u_*``),
reads each view's budget terms from ``OUT/geometry/<row>.json``, and, because each term is linear
in its constant or in its square root, gives the share of plants whose truth lies within ±2u for
any setting without measuring again. The fusion is sunkit's own (``fuse_plant``).

    .venv/bin/sunkit synth /tmp/unc/tune --plants 60 --seed 31337
    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/tune_uncertainty.py /tmp/unc/tune --out /tmp/unc/tune_unit

prints the coverage of the default constants and a grid of the thickness constants
(``benchmarks/measurement.md``, "Uncertainty per number").
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import json
import math
from pathlib import Path

import pandas as pd

from sunkit.batch import run_measure
from sunkit.measure import MeasureConfig, ViewMeasurement, fuse_plant
from sunkit.stats import read_plants, uncertainty_coverage

UNIT = {f.name: 1.0 for f in dataclasses.fields(MeasureConfig) if f.name.startswith("u_")}


def _view_u(budget: dict, view: str, trait: str, c: MeasureConfig) -> float:
    """The view's u of one trait at constants ``c`` from its terms at unit constants."""
    if not budget:
        return float("nan")
    if view == "front":
        e, fit, extra = c.u_edge_disc_px, 1.0, 0.0
    else:
        e = c.u_edge_band_px
        fit = c.u_plane_corr_points if trait == "thickness" else 1.0
        extra = c.u_axis_band * budget.get("axis_mm", 0.0) if trait == "thickness" else c.u_side_width * budget.get(
            "width_mm", 0.0)
    depth = budget["depth_mm"] * (math.sqrt(c.u_depth_corr_px) if "fit_mm" in budget else 1.0)
    return math.sqrt((e * budget["boundary_mm"]) ** 2 + depth**2 + fit * budget.get("fit_mm", 0.0) ** 2 + extra**2)


def coverage(views: list[tuple[dict, dict]], truth: pd.DataFrame, c: MeasureConfig, fuse: str) -> pd.DataFrame:
    """Coverage at k = 2 of the fused plants for constants ``c``."""
    by_plant: dict[str, list[ViewMeasurement]] = {}
    for record, budgets in views:
        v = ViewMeasurement.from_dict(record)
        v = dataclasses.replace(v, diameter_u_mm=_view_u(budgets.get("diameter", {}), v.view, "diameter", c),
                                thickness_u_mm=_view_u(budgets.get("thickness", {}), v.view, "thickness", c))
        by_plant.setdefault(v.plant_id, []).append(v)
    plants = pd.DataFrame([fuse_plant(vs, fuse=fuse).to_dict() for vs in by_plant.values()])
    return uncertainty_coverage(plants, truth).set_index("trait")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("data", type=Path, help="a synthetic set (samples.csv, truth.csv)")
    ap.add_argument("--out", type=Path, required=True, help="run folder of the unit-constant measurement")
    ap.add_argument("--fuse", default="front")
    args = ap.parse_args()
    unit = MeasureConfig(**UNIT)
    run_measure(args.data / "samples.csv", args.out, masks="labels", fuse=args.fuse, config=unit, progress=False,
                resume=True)
    views = []
    for path in sorted((args.out / "geometry").glob("*.json"), key=lambda p: int(p.stem)):
        doc = json.loads(path.read_text())
        views.append((doc["record"], doc["geometry"]["budgets"]))
    truth = read_plants(args.data / "truth.csv")
    default = coverage(views, truth, MeasureConfig(), args.fuse)
    print("default constants:")
    print(default[["n", "n_within", "coverage", "median_u_mm"]].to_string())
    for e in (0.08, 0.1, 0.12):
        cov = coverage(views, truth, MeasureConfig(u_edge_disc_px=e), args.fuse)
        print(f"u_edge_disc_px={e}: diameter coverage {cov.loc['diameter', 'coverage']:.3f}")
    rows = []
    for e, m, a in itertools.product((0.4, 0.5, 0.6, 0.7, 0.8), (30, 40, 50, 60, 80), (0.05, 0.1)):
        cfg = MeasureConfig(u_edge_band_px=e, u_plane_corr_points=m, u_axis_band=a)
        rows.append((e, m, a, coverage(views, truth, cfg, args.fuse).loc["thickness", "coverage"]))
    grid = pd.DataFrame(rows, columns=["u_edge_band_px", "u_plane_corr_points", "u_axis_band", "coverage"])
    for a, part in grid.groupby("u_axis_band"):
        print(f"thickness coverage, u_axis_band={a}:")
        print(part.pivot_table(index="u_edge_band_px", columns="u_plane_corr_points", values="coverage").round(3))


if __name__ == "__main__":
    main()
