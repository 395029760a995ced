"""Accuracy of measure_view + fuse_plant on the independent scene generator (``sunkit.synth.independent``).

That generator shares no code with the rest of ``sunkit.synth``: other head shapes, cameras
(Azure-Kinect-like 1024x768, ZED-like 1280x720, a 640x480) and depth-noise models. Usage (N plants,
front + side view each)::

    .venv/bin/python benchmarks/independent_scenes.py --plants 40 --seed 1

Results: ``benchmarks/measurement.md``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sunkit.synth.independent import CAMERAS, make_pair  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--plants", type=int, default=40)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--camera", default=None, choices=[None, *CAMERAS])
    ap.add_argument("--fuse", default="mean")
    ap.add_argument("--save", type=Path, default=None, help="write the per-plant table here")
    ap.add_argument("--dump", type=int, default=None, help="pickle the scenes of this plant index (debugging)")
    ap.add_argument("--config", default=None, help="JSON dict of MeasureConfig overrides")
    args = ap.parse_args(argv)
    import json

    import pandas as pd

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from accuracy_measure import DIAMETER_EDGES, THICKNESS_EDGES, interval_table

    from sunkit.measure import MeasureConfig, fuse_plant, measure_view

    config = MeasureConfig(**json.loads(args.config)) if args.config else None

    rng = np.random.default_rng(args.seed)
    rows = []
    for i in range(args.plants):
        pid = f"q{i:04d}"
        scenes = make_pair(rng, pid, camera=args.camera)
        if args.dump == i:
            import pickle

            with open(f"independent_scene_{i}.pkl", "wb") as fh:
                pickle.dump([(s.capture, s.masks, s.view, s.diameter_mm, s.thickness_mm) for s in scenes], fh)
        views = [measure_view(s.capture, s.masks, view=s.view, config=config) for s in scenes]
        pm = fuse_plant(views, fuse=args.fuse, plant_id=pid)
        rows.append(dict(pm.to_dict(), diameter_mm_true=scenes[0].diameter_mm, thickness_mm_true=scenes[0].thickness_mm,
                         camera=scenes[0].camera, failed=";".join(v.error for v in views if not v.ok)))
    df = pd.DataFrame(rows)
    y = df.diameter_mm_true.to_numpy()
    tab = interval_table("diameter", y, df.diameter_mm.to_numpy(), DIAMETER_EDGES)
    tab += interval_table("diameter_front", y, df.diameter_front_mm.to_numpy(), DIAMETER_EDGES)
    tab += interval_table("diameter_side", y, df.diameter_side_mm.to_numpy(), DIAMETER_EDGES)
    tab += interval_table("thickness", df.thickness_mm_true.to_numpy(), df.thickness_mm.to_numpy(), THICKNESS_EDGES)
    pd.set_option("display.width", 160)
    print(f"independent scenes: {args.plants} plants, seed {args.seed}, cameras {sorted(df.camera.unique())}, "
          f"{(df.failed != '').sum()} plants with a failed view")
    print(pd.DataFrame(tab).to_string(index=False, float_format=lambda v: f"{v:.3f}"))
    df["t_err_pct"] = 100 * (df.thickness_mm / df.thickness_mm_true - 1)
    worst = df.reindex(df.t_err_pct.abs().sort_values(ascending=False).index).head(5)
    print("largest thickness errors:")
    print(worst[["plant_id", "camera", "thickness_mm", "thickness_mm_true", "t_err_pct", "diameter_side_mm",
                 "diameter_mm_true", "flags"]].to_string(index=False, float_format=lambda v: f"{v:.1f}"))
    if args.save:
        args.save.mkdir(parents=True, exist_ok=True)
        df.to_csv(args.save / "plants.csv", index=False)
    return 0


if __name__ == "__main__":
    sys.exit(main())
