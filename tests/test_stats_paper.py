"""sunkit.stats.paper: the paper's Tables 4-5 (Agriculture 2025, 15(21), 2180) as printed, in mm."""

import numpy as np
import pandas as pd
import pytest

from sunkit.stats import compare_with_paper, interval_table, paper_measurement_table


def test_paper_measurement_table_overall_rows_in_mm():
    t = paper_measurement_table().set_index(["trait", "interval"])
    assert t.loc[("diameter", "overall"), ["r2", "mae_mm", "rmse_mm"]].tolist() == pytest.approx([0.95, 6.4, 6.9])
    assert t.loc[("thickness", "overall"), ["r2", "mae_mm", "rmse_mm"]].tolist() == pytest.approx([0.926, 2.7, 2.8])


def test_paper_measurement_table_intervals_use_sunkit_labels():
    t = paper_measurement_table()
    assert set(t["interval"]) == {"overall", "<170", "170-220", ">220", "<28", "28-40", ">40"}


def test_compare_with_paper_keeps_our_rows_and_adds_paper_columns():
    ours = pd.concat([
        interval_table([150.0, 180.0, 230.0], [151.0, 182.0, 228.0], trait="diameter"),
        interval_table([25.0, 30.0, 45.0], [26.0, 29.0, 44.0], trait="thickness"),
    ], ignore_index=True)
    cmp = compare_with_paper(ours)
    assert len(cmp) == len(ours) and cmp.loc[0, "r2_paper"] == pytest.approx(0.95)
    assert np.isnan(cmp.set_index(["trait", "interval"]).loc[("diameter", "<170"), "mae_mm_paper"])
