"""A small measurement run on disk for the evaluation and table tests (no test functions here)."""

import numpy as np
import pandas as pd


def write_run_files(tmp_path):
    """A measurements.csv with repeats, a plants.csv with one failed thickness, and a truth.csv."""
    rng = np.random.default_rng(2024)
    n = 40
    ids = [f"P{i:03d}" for i in range(n)]
    d = rng.uniform(140.0, 250.0, n)
    t = rng.uniform(20.0, 48.0, n)
    meas = pd.DataFrame({
        "plant_id": ids,
        "diameter_mm_1": np.round(d + rng.normal(0, 1.0, n), 1),
        "diameter_mm_2": np.round(d + rng.normal(0, 1.0, n), 1),
        "diameter_mm_3": np.round(d + rng.normal(0, 1.0, n), 1),
        "thickness_mm_1": np.round(t + rng.normal(0, 0.5, n), 1),
        "thickness_mm_2": np.round(t + rng.normal(0, 0.5, n), 1),
    })
    meas.loc[5, "diameter_mm_3"] = np.nan  # a blank repeat
    plants = pd.DataFrame({
        "plant_id": ids,
        "diameter_mm": d + rng.normal(0.5, 3.0, n),
        "thickness_mm": t + rng.normal(-0.2, 1.0, n),
        "diameter_front_mm": d + rng.normal(0.0, 3.0, n),
        "diameter_side_mm": d + rng.normal(0.0, 4.0, n),
        "n_views": 2,
    })
    plants.loc[7, "thickness_mm"] = np.nan  # a failed plant
    truth = pd.DataFrame({"plant_id": ids, "diameter_mm": d, "thickness_mm": t})
    meas.to_csv(tmp_path / "measurements.csv", index=False)
    plants.to_csv(tmp_path / "plants.csv", index=False)
    truth.to_csv(tmp_path / "truth.csv", index=False)
    return tmp_path, meas, plants
