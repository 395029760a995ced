"""Coverage of the uncertainty budget's constants on a labelled synthetic set (the tuning study).

Measures the set once from its label masks (their defaults, ``MeasureConfig.for_masks("labels")``)
with every budget constant at 1 (``MeasureConfig.u_*``),
reads each view's budget terms from ``OUT/geometry/<row>.json``, and, because each term is linear
in its constant or in its square root, gives the share of plants whose truth lies within ±2u for
any setting without measuring again. The fusion is sunkit's own (``fuse_plant``).

    .venv/bin/sunkit synth /tmp/unc/tune --plants 60 --seed 31337
    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/tune_uncertainty.py /tmp/unc/tune --out /tmp/unc/tune_unit

prints the coverage of the default constants and a grid of the thickness constants
(``benchmarks/measurement.md``, "Uncertainty per number"). Several sets are pooled (plant ids kept
apart) and reported one by one and together:

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/tune_uncertainty.py /tmp/unc/tune runs/tuneall --out /tmp/unc/pool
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
        e, fit, extra = c.u_edge_disc_px, 1.0, c.u_hidden_outline * budget.get("hidden_mm", 0.0)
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


def _load(data: Path, out: Path, fuse: str, prefix: str, masks: str = "labels") -> tuple[list, pd.DataFrame]:
    """Measure ``data`` at unit constants into ``out`` (resumable) from ``masks`` (``"labels"`` or the
    shipped ``"model"``'s, one thread) and read its views' budget terms and truth, plant ids
    prefixed with ``prefix`` so that several sets can be pooled."""
    config = MeasureConfig.for_masks(masks, **UNIT)
    run_measure(data / "samples.csv", out, masks=masks, fuse=fuse, config=config, progress=False, resume=True,
                threads=1)
    views = []
    for path in sorted((out / "geometry").glob("*.json"), key=lambda p: int(p.stem)):
        doc = json.loads(path.read_text())
        record = dict(doc["record"], plant_id=prefix + doc["record"]["plant_id"])
        views.append((record, doc["geometry"]["budgets"]))
    truth = read_plants(data / "truth.csv")
    truth = truth.assign(plant_id=prefix + truth["plant_id"].astype(str))
    return views, truth


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("data", type=Path, nargs="+", help="synthetic or labelled sets (samples.csv, truth.csv)")
    ap.add_argument("--out", type=Path, required=True,
                    help="run folder of the unit-constant measurement (with several sets: one subfolder each)")
    ap.add_argument("--fuse", default="front")
    ap.add_argument("--masks", choices=("labels", "model"), default="labels",
                    help="mask source; the model's constants are MeasureConfig.for_masks('model')'s")
    args = ap.parse_args()
    base = MeasureConfig.for_masks(args.masks)
    parts = {}
    for i, d in enumerate(args.data):
        many = len(args.data) > 1
        parts[d.name if many else "all"] = _load(d, args.out / f"{i}_{d.name}" if many else args.out, args.fuse,
                                                 f"s{i}:" if many else "", args.masks)
    if len(parts) > 1:
        parts["all"] = ([v for vs, _ in parts.values() for v in vs], pd.concat([t for _, t in parts.values()]))

    def cov(c: MeasureConfig, trait: str) -> dict[str, float]:
        return {name: coverage(v, t, c, args.fuse).loc[trait, "coverage"] for name, (v, t) in parts.items()}

    for name, (v, t) in parts.items():
        print(f"default constants, {name}:")
        print(coverage(v, t, base, args.fuse)[["n", "n_within", "coverage", "median_u_mm"]].to_string())
    if args.masks == "model":
        _model_grid(parts, cov, base)
        return
    for e in (0.08, 0.1, 0.12):
        print(f"u_edge_disc_px={e}: diameter coverage",
              {k: round(x, 3) for k, x in cov(base.replace(u_edge_disc_px=e), "diameter").items()})
    rows = []
    for e, m, a in itertools.product((0.4, 0.5, 0.6, 0.7, 0.8), (30, 40, 50, 60, 80), (0.05, 0.1)):
        cfg = base.replace(u_edge_band_px=e, u_plane_corr_points=m, u_axis_band=a)
        rows.append({"u_edge_band_px": e, "u_plane_corr_points": m, "u_axis_band": a, **cov(cfg, "thickness")})
    grid = pd.DataFrame(rows)
    for a, part in grid.groupby("u_axis_band"):
        for name in parts:
            print(f"thickness coverage, u_axis_band={a}, {name}:")
            print(part.pivot_table(index="u_edge_band_px", columns="u_plane_corr_points", values=name).round(3))


#: The model-mask grid (``benchmarks/measurement.md``, "A model's masks"): the boundary localisation
#: of a segmentation model's outline, pixels, per trait.
MODEL_GRID = {"u_edge_disc_px": (0.12, 0.25, 0.5, 0.75, 1.0, 1.25, 1.5, 2.0, 2.5, 3.0, 4.0),
              "u_edge_band_px": (0.6, 1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0, 8.0)}


def _pick(table: pd.DataFrame, name: str, parts: list[str]) -> float:
    """The rule of the model-mask constants: nearest 95 % on the union ("all"), among the settings
    whose every part lies within 90-98 % (all settings when none does), ties to the smaller."""
    ok = table[table[parts].ge(0.90).all(axis=1) & table[parts].le(0.98).all(axis=1)]
    pool = ok if len(ok) else table
    gap = (pool["all"] - 0.95).abs()
    return float(pool.loc[gap == gap.min(), name].min())


def _model_grid(parts: dict, cov, base: MeasureConfig) -> None:
    """Apply the rule of the model-mask constants (``benchmarks/measurement.md``, "A model's masks"):
    first the thickness's ``u_edge_band_px`` (the side view's boundary), then, with it, the
    diameter's ``u_edge_disc_px``; print each trait's coverage along its constant and the choice."""
    names = [k for k in parts if k != "all"] or ["all"]
    band_rows = [{"u_edge_band_px": e, **cov(base.replace(u_edge_band_px=e), "thickness")}
                 for e in MODEL_GRID["u_edge_band_px"]]
    band = pd.DataFrame(band_rows)
    e_band = _pick(band, "u_edge_band_px", names)
    print("thickness coverage along u_edge_band_px:")
    print(band.round(3).to_string(index=False))
    disc_rows = [{"u_edge_disc_px": e, **cov(base.replace(u_edge_band_px=e_band, u_edge_disc_px=e), "diameter")}
                 for e in MODEL_GRID["u_edge_disc_px"]]
    disc = pd.DataFrame(disc_rows)
    e_disc = _pick(disc, "u_edge_disc_px", names)
    print(f"diameter coverage along u_edge_disc_px (u_edge_band_px={e_band}):")
    print(disc.round(3).to_string(index=False))
    print(f"chosen by the rule: u_edge_band_px={e_band}, u_edge_disc_px={e_disc}")


if __name__ == "__main__":
    main()
