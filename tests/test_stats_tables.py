"""sunkit.stats.tables: pairs, interval and metrics tables, residual summary, view table."""


import numpy as np
import pandas as pd
import pytest
from sklearn import metrics as skm
from test_stats_helpers import write_run_files

from sunkit.errors import DataFileError, ValidationError
from sunkit.io import read_measurements
from sunkit.stats import interval_table, metrics_table, pairs_table, read_plants, residual_summary, view_table


@pytest.fixture
def run_files(tmp_path):
    """A measurements.csv with repeats, a plants.csv with one failed thickness, and a truth.csv."""
    return write_run_files(tmp_path)


def test_pairs_table_missing_column_raises():
    with pytest.raises(ValidationError, match="thickness_mm"):
        pairs_table(pd.DataFrame({"plant_id": ["a"], "diameter_mm": [1.0]}),
                    pd.DataFrame({"plant_id": ["a"], "diameter_mm": [1.0], "thickness_mm": [1.0]}))


def test_pairs_table_duplicate_plant_raises():
    df = pd.DataFrame({"plant_id": ["a", "a"], "diameter_mm": [1.0, 2.0], "thickness_mm": [1.0, 2.0]})
    with pytest.raises(ValidationError, match="duplicates"):
        pairs_table(df, df.iloc[:1])


def test_pairs_table_residual_and_error_signs():
    pred = pd.DataFrame({"plant_id": [1], "diameter_mm": [190.0], "thickness_mm": [30.0]})
    ref = pd.DataFrame({"plant_id": ["1"], "diameter_mm": [200.0], "thickness_mm": [29.0]})
    t = pairs_table(pred, ref).set_index("trait")
    assert (t.loc["diameter", "residual_mm"], t.loc["diameter", "error_mm"]) == (10.0, -10.0)


def test_interval_table_empty_interval_kept_with_zero_n():
    t = interval_table([150.0, 160.0], [151.0, 158.0], trait="diameter")
    assert t.set_index("interval").loc[">220", "n"] == 0 and np.isnan(t.set_index("interval").loc[">220", "rmse"])


def test_metrics_table_unknown_trait_only_overall():
    pairs = pd.DataFrame({"trait": ["tilt"] * 3, "measured_mm": [1.0, 2.0, 3.0], "predicted_mm": [1.0, 2.0, 3.5]})
    assert metrics_table(pairs)["interval"].tolist() == ["overall"]


def test_residual_summary_shares_and_worst_plant():
    pairs = pd.DataFrame({
        "plant_id": ["a", "b", "c", "d"], "trait": "diameter",
        "measured_mm": [150.0, 170.0, 190.0, 210.0], "residual_mm": [2.0, -1.0, 3.0, -6.0],
    })
    row = residual_summary(pairs).iloc[0]
    assert (row["under_share"], row["over_share"], row["worst_plant"]) == (0.5, 0.5, "d")
    assert row["size_trend"] == pytest.approx(-0.4)


def test_view_table_rows_per_source(run_files):
    d, _, plants = run_files
    ref = read_measurements(d / "measurements.csv")
    t = view_table(plants, ref).set_index("source")
    expected = skm.mean_absolute_error(ref["diameter_mm"], plants["diameter_side_mm"])
    assert list(t.index) == ["front", "side", "fused"] and t.loc["side", "mae"] == pytest.approx(expected)


def test_read_plants_ids_as_text_and_blanks_as_nan(run_files):
    d, _, plants = run_files
    got = read_plants(d / "plants.csv")
    assert got["plant_id"].tolist() == plants["plant_id"].tolist()
    assert np.isnan(got.loc[7, "thickness_mm"]) and got["diameter_mm"].dtype == np.float64
    (d / "ids.csv").write_text("plant_id,diameter_mm\n007,\n")
    assert read_plants(d / "ids.csv")["plant_id"].tolist() == ["007"]
    with pytest.raises(DataFileError, match="not found"):
        read_plants(d / "nope.csv")
