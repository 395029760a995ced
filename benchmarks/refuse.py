"""Fuse a measurement run's views again under other fusion settings, without measuring again.

Usage::

    .venv/bin/python benchmarks/refuse.py RUN TRUTH_CSV [RUN TRUTH_CSV ...] --disagree-rule larger front
    .venv/bin/python benchmarks/refuse.py RUN TRUTH_CSV [RUN TRUTH_CSV ...] --withhold-ambiguous
    .venv/bin/python benchmarks/refuse.py RUN TRUTH_CSV [RUN TRUTH_CSV ...] --withhold-larger-side
    .venv/bin/python benchmarks/refuse.py RUN TRUTH_CSV [RUN TRUTH_CSV ...] --withhold-far-apart 0.5

``RUN`` is the output folder of ``sunkit measure`` (its ``views.csv`` and ``provenance.json``).
Each plant's views (``views.csv``, values as written: 0.01 mm) go through
:func:`sunkit.measure.fuse_plant` with the run's ``fuse`` rule and each ``disagree_rule`` given;
the plants are scored against ``TRUTH_CSV`` as ``eval_field.py`` scores them, per run and over all
runs together (``benchmarks/field.md``, "Two views that disagree on field scenes").
``--withhold-ambiguous`` instead fuses every run with the default rule, without and with
``fuse_plant(withhold_ambiguous=True)`` (``benchmarks/field.md``, "A close call that nothing
confirms"). ``--withhold-larger-side`` fuses every run without and with
``fuse_plant(withhold_larger_side=True)`` and adds the thickness columns (``benchmarks/field.md``,
"A side view larger than its front"). ``--withhold-far-apart FRAC`` the same with
``fuse_plant(withhold_far_apart=FRAC)`` (``benchmarks/field.md``, "Two views more than half apart").
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parent))


def refuse(run: Path, **fusion) -> pd.DataFrame:
    """The plants of ``run`` fused again with ``fuse_plant(**fusion)`` (the run's ``fuse`` unless given)."""
    from sunkit.measure import ViewMeasurement, fuse_plant

    prov = json.loads((run / "provenance.json").read_text())
    fusion.setdefault("fuse", (prov.get("parameters") or {}).get("fuse", "front"))
    names = {f.name for f in dataclasses.fields(ViewMeasurement)} - {"params", "geometry"}
    views = pd.read_csv(run / "views.csv", dtype={"plant_id": str, "flags": str, "error": str})
    plants = []
    for pid, rows in views.groupby("plant_id", sort=False):
        vs = [ViewMeasurement.from_dict({k: (None if isinstance(v, float) and np.isnan(v) else v)
                                         for k, v in r.items() if k in names})
              for r in rows.to_dict("records") if r["view"] in ("front", "side")]
        plants.append(fuse_plant(vs, plant_id=str(pid), **fusion).to_dict())
    return pd.DataFrame(plants)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("pairs", nargs="+", help="RUN TRUTH_CSV pairs")
    ap.add_argument("--disagree-rule", nargs="+", default=["larger", "front"])
    ap.add_argument("--withhold-ambiguous", action="store_true",
                    help="compare withhold_ambiguous off and on (the default disagree rule) instead")
    ap.add_argument("--withhold-larger-side", action="store_true",
                    help="compare withhold_larger_side off and on (the default disagree rule), thickness included")
    ap.add_argument("--withhold-far-apart", type=float, default=None, metavar="FRAC",
                    help="compare withhold_far_apart None and FRAC (the default disagree rule), thickness included")
    args = ap.parse_args(argv)
    if len(args.pairs) % 2:
        ap.error("give RUN TRUTH_CSV pairs")
    from eval_field import score, score_pooled

    runs = [(Path(a), Path(b)) for a, b in zip(args.pairs[::2], args.pairs[1::2], strict=True)]
    cols = ["diameter_mape", "diameter_r2", "diameter_coverage", "diameter_off_15pct", "diameter_off_15pct_unflagged",
            "diameter_worst_pct"]
    if args.withhold_far_apart is not None:
        cols += ["thickness_mape", "thickness_r2", "thickness_coverage"]
        settings = [(f"withhold_far_apart={v}", {"withhold_far_apart": v}) for v in (None, args.withhold_far_apart)]
    elif args.withhold_larger_side:
        cols += ["thickness_mape", "thickness_r2", "thickness_coverage"]
        settings = [(f"withhold_larger_side={on}", {"withhold_larger_side": on}) for on in (False, True)]
    elif args.withhold_ambiguous:
        settings = [(f"withhold_ambiguous={on}", {"withhold_ambiguous": on}) for on in (False, True)]
    else:
        settings = [(rule, {"disagree_rule": rule}) for rule in args.disagree_rule]
    print("| run | fusion | " + " | ".join(cols) + " |")
    print("|---" * (len(cols) + 2) + "|")
    for label, fusion in settings:
        fused = []
        for run, truth in runs:
            plants = refuse(run, **fusion)
            s = score(plants, truth)
            print(f"| {run} | {label} | " + " | ".join(str(s[c]) for c in cols) + " |")
            fused.append((plants, truth))
        if len(runs) > 1:
            s = score_pooled(fused)
            print(f"| all {len(runs)} runs | {label} | " + " | ".join(str(s[c]) for c in cols) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
