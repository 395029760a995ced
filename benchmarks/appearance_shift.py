"""A copy of a dataset whose colour images look different: how much does the model's accuracy depend on one look?

Writes a copy of a dataset folder in which only the RGB images change, with one of the shifts of
``sunkit.synth.appearance`` (hue, white_balance, blur, noise, jpeg, gamma; their units are in that
module's docstring), drawn per image from the seed. Then score it exactly like the original, e.g.
(the tuning set; never the benchmark card for a choice)::

    .venv/bin/python benchmarks/appearance_shift.py runs/tuneall runs/shift_hue20 --shift hue --amount 20
    .venv/bin/python benchmarks/eval_segmentation.py runs/shift_hue20 --out runs/tune_hue20 --e2e-only --no-oracle

Results: ``benchmarks/segmentation.md`` ("Other looks").
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from sunkit.io import read_samples  # noqa: E402
from sunkit.synth.appearance import SHIFTS, write_shifted_copy  # noqa: E402


def main(argv: list[str] | None = None) -> Path:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("data", help="dataset folder with samples.csv and truth.csv")
    p.add_argument("out", help="folder to write the shifted copy into")
    p.add_argument("--shift", choices=SHIFTS, required=True)
    p.add_argument("--amount", type=float, required=True)
    p.add_argument("--seed", type=int, default=0)
    ns = p.parse_args(argv)
    out = write_shifted_copy(ns.data, ns.out, shift=ns.shift, amount=ns.amount, seed=ns.seed)
    print(f"{len(read_samples(out / 'samples.csv'))} colour images ({ns.shift} {ns.amount:g}) -> {out}")
    return out


if __name__ == "__main__":
    main()
