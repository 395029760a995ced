"""A training set that mixes sets (crop sets or datasets): the first N rows of each, in one ``samples.csv``.

Usage::

    .venv/bin/python benchmarks/crop_mix.py OUT_DIR DIR:N [DIR:N ...]

Each ``DIR`` is a folder with a ``samples.csv`` (``sunkit synth-crops``, ``sunkit synth`` or a
dataset card); its first ``N`` rows are taken (their ``split`` kept), their file paths rewritten
relative to ``OUT_DIR``, and all rows written to ``OUT_DIR/samples.csv`` in the order given (plant
ids prefixed by the folder name, so that they stay distinct). Nothing is copied. Used for
``benchmarks/recipes/edge.field_mix.train.yaml`` and ``mbla-yolo.field-mix.train.yaml``.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import pandas as pd

PATHS = ("color", "depth", "intrinsics", "labels")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("out", type=Path)
    ap.add_argument("sets", nargs="+", metavar="DIR:N")
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    parts = []
    for item in args.sets:
        folder, _, n = item.rpartition(":")
        if not folder or not n.isdigit():
            ap.error(f"{item!r}: expected DIR:N")
        src = Path(folder)
        df = pd.read_csv(src / "samples.csv", dtype={"plant_id": str}).head(int(n))
        if len(df) < int(n):
            ap.error(f"{src}/samples.csv has {len(df)} rows, fewer than {n}")
        for col in PATHS:
            df[col] = [os.path.relpath((src / p).resolve(), args.out.resolve()) for p in df[col]]
        parts.append(df.assign(plant_id=src.name + "_" + df["plant_id"]))
    mix = pd.concat(parts, ignore_index=True)
    mix.to_csv(args.out / "samples.csv", index=False)
    print(f"wrote {args.out / 'samples.csv'}: {len(mix)} rows from {len(parts)} sets")
    return 0


if __name__ == "__main__":
    sys.exit(main())
