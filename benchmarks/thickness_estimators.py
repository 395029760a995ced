"""The thickness estimator on model masks: every candidate on one segmentation's predicted masks.

Usage::

    .venv/bin/python benchmarks/thickness_estimators.py SEGMENT_DIR DATASET_DIR --out DIR [--quantiles]

``SEGMENT_DIR`` is the output of ``sunkit segment`` on ``DATASET_DIR/samples.csv`` (its
``samples.csv`` lists the predicted label files, e.g. ``runs/NAME/segment`` of
``benchmarks/eval_segmentation.py``). Each candidate ``MeasureConfig`` (only the thickness
estimator differs) measures those masks as ``eval_segmentation.py`` does (``run_measure(...,
masks="labels")``, default fusion) into ``DIR/<candidate>``; its plants are scored vs
``DATASET_DIR/truth.csv``. Prints a markdown table and writes ``DIR/summary.json``
(``benchmarks/segmentation.md``, "The thickness estimator on model masks").

``--quantiles`` scores the ``planes`` estimator's envelope quantiles instead
(``MeasureConfig.envelope_q`` on top of ``MeasureConfig.for_masks("model")``;
``benchmarks/segmentation.md``, "Model masks: the band's envelope quantile").
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

sys.path.insert(0, str(Path(__file__).resolve().parent))

CANDIDATES = {
    "planes": {"thickness_method": "planes"},
    "sectors_q0.5": {"thickness_method": "sectors", "thickness_quantile": 0.5},
    "sectors_q0.7": {"thickness_method": "sectors", "thickness_quantile": 0.7},
    "sectors_q0.85": {"thickness_method": "sectors", "thickness_quantile": 0.85},
    "curves_q0.5": {"thickness_method": "curves", "thickness_quantile": 0.5},
    "curves_q0.7": {"thickness_method": "curves", "thickness_quantile": 0.7},
    "extent": {"thickness_method": "extent"},
}
"""The candidates named in the rule, before any was scored."""

QUANTILES = {f"planes_q{q:g}": {"envelope_q": q} for q in (0.03, 0.0, 0.06, 0.10, 0.20)}
"""The envelope quantiles named in their rule (0.03 the class default), before any was scored."""


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("segment", type=Path)
    ap.add_argument("data", type=Path)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--only", nargs="+", choices=sorted(CANDIDATES | QUANTILES), help="score these candidates only")
    ap.add_argument("--quantiles", action="store_true", help="the envelope quantiles of model masks instead")
    args = ap.parse_args(argv)
    from eval_field import score

    from sunkit.batch import run_measure
    from sunkit.measure import MeasureConfig

    summary = {}
    candidates = QUANTILES if args.quantiles else CANDIDATES
    for name, settings in candidates.items():
        if args.only and name not in args.only:
            continue
        run = args.out / name
        config = MeasureConfig.for_masks("model", **settings) if args.quantiles else MeasureConfig(**settings)
        run_measure(args.segment / "samples.csv", run, masks="labels", config=config, progress=False, resume=True)
        summary[name] = {**settings, **score(run / "plants.csv", args.data / "truth.csv")}
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
    cols = ["thickness_mape", "thickness_r2", "thickness_coverage", "diameter_mape"]
    print("| estimator | " + " | ".join(cols) + " | plants with a thickness |")
    print("|---" * (len(cols) + 2) + "|")
    for name, s in summary.items():
        n = round(s["thickness_coverage"] * s["plants"])
        print(f"| {name} | " + " | ".join(str(s[c]) for c in cols) + f" | {n} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
