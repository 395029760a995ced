"""Build the held-out tuning set for predictor settings (never the benchmark card).

Usage::

    .venv/bin/python benchmarks/make_tuning_set.py [--train data/train] [--out runs/tuneall]
        [--plants 120] [--seed 777]

The set joins two sources that the shipped weights never trained on:

- the ``val`` split of the ``train`` card (``data/train``, built by ``sunkit dataset build train``):
  53 plants, plant ids kept;
- ``--plants`` plants generated with another seed (``sunkit.synth.generate_dataset``, mixed cameras,
  default profile) into ``OUT/extra``; their plant ids get a ``t`` prefix so the two never collide.

``OUT/samples.csv`` (absolute paths), ``OUT/truth.csv`` and ``OUT/measurements.csv`` are what
``benchmarks/eval_segmentation.py OUT`` reads. Predictor settings (test-time flip, mask thresholds)
are chosen here; the benchmark card then reports them without having been looked at.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parents[1]


def _absolute(df: pd.DataFrame, folder: Path) -> pd.DataFrame:
    df = df.copy()
    for col in ("color", "depth", "intrinsics", "labels"):
        df[col] = [str((folder / v).resolve()) if isinstance(v, str) and v else v for v in df[col]]
    return df


def main(argv: list[str] | None = None) -> Path:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--train", type=Path, default=ROOT / "data" / "train")
    p.add_argument("--out", type=Path, default=ROOT / "runs" / "tuneall")
    p.add_argument("--plants", type=int, default=120)
    p.add_argument("--seed", type=int, default=777)
    ns = p.parse_args(argv)
    if not (ns.train / "samples.csv").is_file():
        sys.exit(f"{ns.train}/samples.csv: not found; run `sunkit dataset build train --out {ns.train}` first")
    from sunkit.synth import generate_dataset

    out = ns.out
    extra = out / "extra"
    if not (extra / "samples.csv").is_file():
        generate_dataset(extra, n_plants=ns.plants, seed=ns.seed, camera="mixed")
    parts: dict[str, list[pd.DataFrame]] = {"samples.csv": [], "truth.csv": [], "measurements.csv": []}
    for folder, prefix, split in ((ns.train, "", "val"), (extra, "t", None)):
        s = pd.read_csv(folder / "samples.csv", dtype={"plant_id": str})
        if split is not None:
            s = s[s["split"] == split]
        ids = set(s["plant_id"])
        s = _absolute(s, folder)
        s["plant_id"] = prefix + s["plant_id"]
        parts["samples.csv"].append(s)
        for name in ("truth.csv", "measurements.csv"):
            t = pd.read_csv(folder / name, dtype={"plant_id": str})
            t = t[t["plant_id"].isin(ids)].copy()
            t["plant_id"] = prefix + t["plant_id"]
            parts[name].append(t)
    out.mkdir(parents=True, exist_ok=True)
    for name, frames in parts.items():
        pd.concat(frames, ignore_index=True).to_csv(out / name, index=False)
    n = pd.concat(parts["samples.csv"])["plant_id"].nunique()
    print(f"wrote {out / 'samples.csv'}: {n} plants")
    return out / "samples.csv"


if __name__ == "__main__":
    main()
