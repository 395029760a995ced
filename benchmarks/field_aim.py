"""Field scenes whose neighbouring head is nearer the image centre than the plant measured.

Usage::

    .venv/bin/python benchmarks/field_aim.py --seed SEED --plants N [--profile field] [--out CSV]
        [--run RUN --data DATA]

Rebuilds each plant's scene of ``sunkit synth --seed SEED --profile field`` (the geometry only, no
rendering: :func:`sunkit.synth.writer.plant_scene`) and, for each view, compares the target head's
angle off the optical axis with that of each neighbouring head whose disc centre is in the image and
in sight of the camera (a ray to it meets that head first). The capture contract says a capture is
aimed at its plant; a neighbour nearer the optical axis is where the chain's target rule
(:class:`sunkit.seg.target.TargetRule`: the lowest ``off_axis_deg + depth_weight_deg_per_m x
depth_m``) can take a neighbour for the plant. With ``--run`` (a ``sunkit measure`` folder of the
same set) and ``--data`` (the set, for ``truth.csv``), also lists the plants whose diameter is off
by more than 15 % and whether such a neighbour is in one of their views (``benchmarks/field.md``,
"A neighbour nearer the image centre than the plant").
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd

COLUMNS = ["plant_id", "view", "target_deg", "target_z_mm", "neighbour_deg", "neighbour_z_mm",
           "neighbour_diameter_mm", "neighbour_nearer_axis", "neighbour_lower_cost"]


def _off_axis_deg(p: np.ndarray) -> float:
    """Angle (degrees) between the optical axis and the ray to ``p`` (camera frame, mm)."""
    return float(np.degrees(np.arctan2(np.hypot(p[0], p[1]), p[2])))


def view_rows(seed: int, index: int, profile: str = "field", depth_weight_deg_per_m: float | None = None) -> list[dict]:
    """One row per view of plant ``index``: the target's angle off the optical axis (degrees) and
    depth (mm), and those of the most central neighbouring head in sight (NaN without one), with
    whether it is nearer the axis and whether its target-rule cost is lower than the target's."""
    import open3d as o3d

    from sunkit.plots.overlays import project_points
    from sunkit.seg.target import TargetRule
    from sunkit.synth.writer import plant_scene

    w = TargetRule().depth_weight_deg_per_m if depth_weight_deg_per_m is None else depth_weight_deg_per_m
    sc = plant_scene(seed, index, profile=profile)
    pre = sc.preset
    rows = []
    for pose in sc.poses:
        R = pose.R_wc.T
        t = R @ (np.zeros(3) - pose.C)
        best = None
        for nb in sc.plant.neighbours:
            p = R @ (nb.centre_mm - pose.C)
            if p[2] <= 0:
                continue
            u, v = project_points(p, pre)[0]  # the preset's pinhole (fx, fy, cx, cy)
            if not (0 <= u < pre.width and 0 <= v < pre.height):
                continue
            ray = np.concatenate([pose.C, nb.centre_mm - pose.C]).astype(np.float32)[None]
            hit = sc.renderer.scene.cast_rays(o3d.core.Tensor(ray), nthreads=1)
            if int(hit["geometry_ids"].numpy()[0]) not in nb.part_ids:
                continue  # something else is in front of its centre
            a = _off_axis_deg(p)
            if best is None or a < best[0]:
                best = (a, float(p[2]), float(nb.head.diameter_mm))
        ta, tz = _off_axis_deg(t), float(t[2])
        row = {"plant_id": f"p{index + 1:04d}", "view": pose.view, "target_deg": ta, "target_z_mm": tz,
               "neighbour_deg": np.nan, "neighbour_z_mm": np.nan, "neighbour_diameter_mm": np.nan,
               "neighbour_nearer_axis": False, "neighbour_lower_cost": False}
        if best is not None:
            row.update(neighbour_deg=best[0], neighbour_z_mm=best[1], neighbour_diameter_mm=best[2],
                       neighbour_nearer_axis=best[0] < ta,
                       neighbour_lower_cost=best[0] + w * best[1] / 1000 < ta + w * tz / 1000)
        rows.append(row)
    return rows


def tail(run: Path, data: Path, views: pd.DataFrame, off_pct: float = 15.0) -> pd.DataFrame:
    """The plants of ``run`` whose diameter is off truth by more than ``off_pct`` %, with whether a
    view of theirs has a neighbour nearer the optical axis than the plant (``views``: :func:`view_rows`)."""
    plants = pd.read_csv(run / "plants.csv", dtype={"plant_id": str})
    truth = pd.read_csv(data / "truth.csv", dtype={"plant_id": str})[["plant_id", "diameter_mm"]]
    m = plants[["plant_id", "diameter_mm", "flags"]].merge(truth, on="plant_id", suffixes=("", "_true"))
    m["error_pct"] = 100.0 * (m["diameter_mm"] / m["diameter_mm_true"] - 1.0)
    nearer = set(views.loc[views["neighbour_nearer_axis"], "plant_id"])
    out = m[m["error_pct"].abs() > off_pct].copy()
    out["neighbour_nearer_axis"] = out["plant_id"].isin(nearer)
    return out.sort_values("error_pct")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seed", type=int, required=True)
    p.add_argument("--plants", type=int, required=True)
    p.add_argument("--profile", default="field")
    p.add_argument("--out", type=Path, default=None, help="CSV of the rows (one per view)")
    p.add_argument("--run", type=Path, default=None, help="sunkit measure folder of the same set")
    p.add_argument("--data", type=Path, default=None, help="the set (truth.csv), with --run")
    ns = p.parse_args(argv)
    if (ns.run is None) != (ns.data is None):
        p.error("--run and --data go together")
    views = pd.DataFrame([r for i in range(ns.plants) for r in view_rows(ns.seed, i, ns.profile)], columns=COLUMNS)
    if ns.out is not None:
        views.to_csv(ns.out, index=False)
    near = views[views["neighbour_nearer_axis"]]
    summary = {"views": len(views), "views_neighbour_nearer_axis": len(near),
               "views_neighbour_lower_cost": int(views["neighbour_lower_cost"].sum()),
               "plants_neighbour_nearer_axis": int(near["plant_id"].nunique()),
               "target_deg_quartiles": [round(float(q), 2) for q in views["target_deg"].quantile([0.25, 0.5, 0.75])]}
    if ns.run is not None:
        t = tail(ns.run, ns.data, views)
        summary["plants_off_15pct"] = len(t)
        summary["of_them_neighbour_nearer_axis"] = int(t["neighbour_nearer_axis"].sum())
        print(t.round(1).to_string(index=False), file=sys.stderr)
    print(json.dumps(summary, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
