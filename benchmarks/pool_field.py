"""Score several measurement runs' plants together against their truths (field tuning sets pooled).

Usage::

    .venv/bin/python benchmarks/pool_field.py RUN DATA [RUN DATA ...]

``RUN`` is a ``sunkit measure`` output folder (its ``plants.csv``, as written), ``DATA`` the dataset
it measured (its ``truth.csv``); e.g. the ``model_central`` folders of ``eval_field.py`` on
``data/field_tune`` and ``data/field_tune2`` (``benchmarks/field.md``: "field tuning, 200").
Prints the pooled :func:`eval_field.score` as JSON.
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
    args = ap.parse_args(argv)
    if len(args.pairs) % 2:
        ap.error("give RUN DATA pairs")
    from eval_field import score_pooled

    runs = [(pd.read_csv(Path(run) / "plants.csv", dtype={"plant_id": str}), Path(data) / "truth.csv")
            for run, data in zip(args.pairs[::2], args.pairs[1::2], strict=True)]
    print(json.dumps(score_pooled(runs), indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
