"""Two ``eval_field.py`` runs of the same sets side by side: a candidate against the defaults.

Usage::

    .venv/bin/python benchmarks/compare_field.py --base BASE_DIR ... --cand CAND_DIR ... --data DATA ...
        [--name D3] [--runs model_central labels] [--out TABLE.md]

Each ``BASE_DIR`` / ``CAND_DIR`` is an ``eval_field.py --out`` folder of the set ``DATA`` at the same
position (its ``model_central`` and ``labels`` runs, or those ``--runs`` names). For every set and mask source the table gives
:func:`eval_field.score` of both runs (``base / cand``) and the number of front views whose
diameter moved by more than 1 % (``views.csv``: a measured diameter that changed, or one measured in
only one of the two runs); the last rows pool the sets per mask source
(:func:`eval_field.score_pooled`). The candidate rules of ``benchmarks/field.md`` read their
conditions off this table.

A MAPE over the plants each run measures mixes two things when the runs measure different plants:
how well each measures, and which plants each withholds. The table's last rows therefore also give,
per mask source and trait, the paired difference on the plants *both* runs measure
(:func:`paired_difference`: candidate minus base mean absolute percentage error, with a 95 %
bootstrap interval over those plants).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parent))

from eval_field import score, score_pooled  # noqa: E402

KEYS = ("diameter_mape", "diameter_r2", "diameter_off_15pct", "diameter_off_15pct_unexplained", "diameter_worst_pct",
        "thickness_mape", "thickness_coverage")
RUNS = ("model_central", "labels")


def fronts_moved(base_views: pd.DataFrame, cand_views: pd.DataFrame, *, rel: float = 0.01) -> int:
    """Front views (matched by plant) whose diameter differs by more than ``rel`` between two runs,
    or is measured in one run only."""
    b = base_views[base_views["view"] == "front"].set_index("plant_id")["diameter_mm"]
    c = cand_views[cand_views["view"] == "front"].set_index("plant_id")["diameter_mm"]
    both = pd.concat([b.rename("b"), c.rename("c")], axis=1)
    n = 0
    for x, y in zip(both["b"], both["c"], strict=True):
        fx, fy = math.isfinite(x), math.isfinite(y)
        n += (fx != fy) or (fx and fy and abs(y - x) > rel * abs(x))
    return int(n)


def _ape(plants: pd.DataFrame, truth_csv: Path, trait: str, prefix: str) -> pd.Series:
    """Absolute percentage error (%) of ``trait`` per plant vs ``truth_csv``, indexed ``prefix + plant_id``."""
    truth = pd.read_csv(truth_csv, dtype={"plant_id": str}).set_index("plant_id")[f"{trait}_mm"]
    got = plants.set_index("plant_id")[f"{trait}_mm"]
    ref = truth.reindex(got.index)
    ape = 100.0 * (got - ref).abs() / ref
    ape.index = [prefix + str(i) for i in ape.index]
    return ape


def _mean_difference(base: np.ndarray, cand: np.ndarray) -> np.ndarray:
    """Mean of ``cand - base`` along the last axis (a :func:`sunkit.stats.bootstrap_ci` metric)."""
    return (cand - base).mean(-1)


def paired_difference(pairs: list[tuple[pd.DataFrame, pd.DataFrame, Path]], trait: str, *,
                      n_boot: int = 4000, seed: int = 0) -> dict:
    """Candidate minus base error on the plants both runs measure, pooled over sets.

    Parameters
    ----------
    pairs : list of (base plants, candidate plants, truth.csv path)
        ``plants.csv`` tables of the two runs of one set each, and that set's truth.
    trait : {"diameter", "thickness"}
    n_boot, seed : int
        Bootstrap resamples of the plants, and their seed (:func:`sunkit.stats.bootstrap_ci`).

    Returns
    -------
    dict
        ``n`` plants measured by both; ``base``, ``cand`` their MAPE (%); ``diff`` cand - base
        (percentage points); ``lo``, ``hi`` its 95 % bootstrap interval (NaN with fewer than two
        plants).
    """
    from sunkit.stats import bootstrap_ci

    b = pd.concat([_ape(bp, truth, trait, f"{k}:") for k, (bp, _, truth) in enumerate(pairs)])
    c = pd.concat([_ape(cp, truth, trait, f"{k}:") for k, (_, cp, truth) in enumerate(pairs)]).reindex(b.index)
    both = b.notna() & c.notna()
    ci = bootstrap_ci(b[both], c[both], metric=_mean_difference, n_boot=n_boot, seed=seed)
    values = {"base": b[both].mean(), "cand": c[both].mean(), "diff": ci.estimate, "lo": ci.low, "hi": ci.high}
    return {"n": int(both.sum()), **{k: round(float(v), 3) for k, v in values.items()}}


def _read(run: Path, name: str) -> pd.DataFrame:
    path = run / name
    if not path.is_file():
        raise SystemExit(f"compare_field: {path} is missing (an eval_field.py --out folder has model_central/ and labels/)")
    return pd.read_csv(path, dtype={"plant_id": str})


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--base", nargs="+", type=Path, required=True)
    ap.add_argument("--cand", nargs="+", type=Path, required=True)
    ap.add_argument("--data", nargs="+", type=Path, required=True)
    ap.add_argument("--name", default="cand")
    ap.add_argument("--runs", nargs="+", default=list(RUNS), help="the eval_field.py runs to compare")
    ap.add_argument("--out", type=Path, default=None)
    ns = ap.parse_args(argv)
    if not len(ns.base) == len(ns.cand) == len(ns.data):
        ap.error("give as many --base, --cand and --data folders")
    head = ["set", "masks", *[f"{k}: base / {ns.name}" for k in KEYS], "fronts moved > 1 %"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    pooled: dict[str, tuple[list, list, int]] = {r: ([], [], 0) for r in ns.runs}
    for base, cand, data in zip(ns.base, ns.cand, ns.data, strict=True):
        truth = data / "truth.csv"
        for r in ns.runs:
            bp, cp = _read(base / r, "plants.csv"), _read(cand / r, "plants.csv")
            moved = fronts_moved(_read(base / r, "views.csv"), _read(cand / r, "views.csv"))
            sb, sc = score(bp, truth), score(cp, truth)
            lines.append("| " + " | ".join([data.name, r, *[f"{sb[k]} / {sc[k]}" for k in KEYS], str(moved)]) + " |")
            bl, cl, m = pooled[r]
            pooled[r] = (bl + [(bp, truth)], cl + [(cp, truth)], m + moved)
    for r, (bl, cl, moved) in pooled.items():
        sb, sc = score_pooled(bl), score_pooled(cl)
        lines.append("| " + " | ".join([f"pooled, {sb['plants']}", r, *[f"{sb[k]} / {sc[k]}" for k in KEYS],
                                        str(moved)]) + " |")
    lines += ["", f"On the plants both runs measure, pooled ({ns.name} minus base, percentage points, 95 % "
              "bootstrap interval):", "", "| masks | trait | plants | base MAPE % | cand MAPE % | difference [interval] |",
              "|---|---|---|---|---|---|"]
    for r, (bl, cl, _) in pooled.items():
        for trait in ("diameter", "thickness"):
            pair = paired_difference([(b, c, t) for (b, t), (c, _) in zip(bl, cl, strict=True)], trait)
            lines.append(f"| {r} | {trait} | {pair['n']} | {pair['base']} | {pair['cand']} | "
                         f"{pair['diff']:+.3f} [{pair['lo']:+.3f}, {pair['hi']:+.3f}] |")
    text = "\n".join(lines) + "\n"
    if ns.out is not None:
        ns.out.parent.mkdir(parents=True, exist_ok=True)
        ns.out.write_text(text)
    print(text, end="")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
