"""A look, not a rule: the front view measured on the first pass's runner-up head.

For every front view flagged ``target_ambiguous`` (with ``--disagreeing``: every front view of two
or more heads whose plant carries ``views_disagree``) in the model-mask runs of the field sets
(``runs/bridge/SET/model_central``, written by ``benchmarks/eval_field.py``), measures the capture
again with the target choice's best head left out (:func:`sunkit.seg.target.choose_runner_up`), so that the
runner-up is measured, and writes the
front, runner-up, side and true diameters (``benchmarks/field.md``, "The runner-up of an ambiguous
front"):

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/field_runner_up.py field_tune field_tune2 field_tune3 \\
        field_tune4 field_tune5 --out runs/runner_up.csv
"""

from __future__ import annotations

import argparse
from pathlib import Path

import pandas as pd

from sunkit.batch.capture import measure_capture
from sunkit.errors import SunkitError
from sunkit.measure import MeasureConfig

ROOT = Path(__file__).resolve().parents[1]


def runner_up_diameter(data: Path, row: pd.Series, config: MeasureConfig) -> float:
    """The front diameter (mm) of manifest ``row`` of ``data`` measured on the runner-up head
    (``measure_capture(..., runner_up=True)``); NaN when that fails."""
    try:
        m = measure_capture(data / row["color"], data / row["depth"], data / row["intrinsics"],
                            plant_id=row["plant_id"], view="front", masks="model", config=config, runner_up=True)
        return m.diameter_mm if m.ok else float("nan")
    except SunkitError:
        return float("nan")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("sets", nargs="+", help="names of field sets under data/ with runs in runs/bridge/")
    ap.add_argument("--out", type=Path, required=True, help="CSV of the fronts looked at")
    ap.add_argument("--disagreeing", action="store_true",
                    help="every front of two or more heads whose plant carries views_disagree, ambiguous or not")
    args = ap.parse_args()
    config = MeasureConfig.for_masks("model")
    rows = []
    for name in args.sets:
        data, run = ROOT / "data" / name, ROOT / "runs" / "bridge" / name / "model_central"
        views, plants = pd.read_csv(run / "views.csv"), pd.read_csv(run / "plants.csv").set_index("plant_id")
        truth = pd.read_csv(data / "truth.csv").set_index("plant_id")
        samples = pd.read_csv(data / "samples.csv")
        front = views["view"] == "front"
        if args.disagreeing:
            disagree = set(plants.index[plants["flags"].fillna("").str.contains("views_disagree")])
            fronts = views[front & (views["n_heads"] >= 2) & views["plant_id"].isin(disagree)]
        else:
            fronts = views[front & views["flags"].fillna("").str.contains("target_ambiguous")]
        for pid in fronts["plant_id"]:
            row = samples[(samples["plant_id"] == pid) & (samples["view"] == "front")].iloc[0]
            plant = plants.loc[pid]
            rows.append({"set": name, "plant_id": pid, "truth_mm": truth.loc[pid, "diameter_mm"],
                         "front_mm": plant["diameter_front_mm"], "runner_up_mm": runner_up_diameter(data, row, config),
                         "side_mm": plant["diameter_side_mm"],
                         "views_disagree": "views_disagree" in str(plant["flags"]),
                         "ambiguous": "target_ambiguous" in str(plant["flags"])})
    args.out.parent.mkdir(parents=True, exist_ok=True)
    pd.DataFrame(rows).to_csv(args.out, index=False, float_format="%.2f")
    print(f"{len(rows)} fronts -> {args.out}")


if __name__ == "__main__":
    main()
