"""Score several measurement runs' plants together against their truths (field tuning sets pooled).

Usage::

    .venv/bin/python benchmarks/pool_field.py RUN DATA [RUN DATA ...]

``RUN`` is a ``sunkit measure`` output folder (its ``plants.csv``, as written), ``DATA`` the dataset
it measured (its ``truth.csv``); e.g. the ``model_central`` folders of ``eval_field.py`` on
``data/field_tune`` and ``data/field_tune2`` (``benchmarks/field.md``: "field tuning, 200").
Prints the pooled :func:`eval_field.score` as JSON. With ``--reasons`` also why the side views
without a thickness have none (``views.csv``: the withholding flag, else the failure's flag),
counted over all runs (``benchmarks/field.md``, "What label masks cannot measure").
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parent))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("pairs", nargs="+", help="RUN DATA pairs")
    ap.add_argument("--reasons", action="store_true", help="count why side views have no thickness")
    args = ap.parse_args(argv)
    if len(args.pairs) % 2:
        ap.error("give RUN DATA pairs")
    from eval_field import score_pooled

    runs = [(pd.read_csv(Path(run) / "plants.csv", dtype={"plant_id": str}), Path(data) / "truth.csv")
            for run, data in zip(args.pairs[::2], args.pairs[1::2], strict=True)]
    out = score_pooled(runs)
    if args.reasons:
        views = pd.concat([pd.read_csv(Path(run) / "views.csv", dtype={"plant_id": str})
                           for run in args.pairs[::2]], ignore_index=True)
        out["side_views"] = int((views["view"] == "side").sum())
        out["side_views_without_thickness"] = no_thickness_reasons(views)
    print(json.dumps(out, indent=1))
    return 0


# the flags that say why a side view has no thickness, most specific first
_REASONS = ("thickness_withheld_boundary_hidden", "thickness_withheld_few_band_points", "too_few_points",
            "band_axis_inconsistent", "no_edge_visible", "implausible_thickness", "implausible_diameter")


def no_thickness_reasons(views: pd.DataFrame) -> dict[str, int]:
    """Side views without a thickness, counted by the first of ``_REASONS`` among their flags
    (``other`` when none), most frequent first."""
    side = views[(views["view"] == "side") & views["thickness_mm"].isna()]
    counts: dict[str, int] = {}
    for flags in side["flags"].fillna("").astype(str):
        have = set(flags.split(";"))
        key = next((r for r in _REASONS if r in have), "other")
        counts[key] = counts.get(key, 0) + 1
    return dict(sorted(counts.items(), key=lambda kv: -kv[1]))


if __name__ == "__main__":
    sys.exit(main())
