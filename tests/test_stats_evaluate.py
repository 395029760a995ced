"""sunkit.stats.evaluate_run and the tables: numbers equal an independent numpy/sklearn computation."""

import json

import numpy as np
import pandas as pd
import pytest
from sklearn import metrics as skm

from sunkit.errors import DataFileError, ValidationError
from sunkit.io import read_measurements
from sunkit.stats import (
    CONTRACT_COLUMNS,
    evaluate_run,
    interval_table,
    metrics_table,
    pairs_table,
    residual_summary,
    view_table,
)


@pytest.fixture
def run_files(tmp_path):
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


def _independent(meas, plants, trait, edges):
    """Reference = mean of the repeats (pandas), metrics with sklearn/numpy, intervals by hand."""
    ref = meas.filter(regex=rf"^{trait}_mm_\d+$").mean(axis=1, skipna=True).to_numpy()
    pred = plants[f"{trait}_mm"].to_numpy()
    ok = ~np.isnan(pred)
    m, p = ref[ok], pred[ok]
    lo, hi = edges
    sel = {"overall": np.ones(m.size, bool), f"<{lo}": m < lo, f"{lo}-{hi}": (m >= lo) & (m <= hi),
           f">{hi}": m > hi}
    out = {}
    for name, s in sel.items():
        out[name] = {
            "n": int(s.sum()),
            "r2": skm.r2_score(m[s], p[s]),
            "mae": skm.mean_absolute_error(m[s], p[s]),
            "rmse": np.sqrt(np.mean((p[s] - m[s]) ** 2)),
            "bias": np.mean(p[s] - m[s]),
            "mape": 100 * skm.mean_absolute_percentage_error(m[s], p[s]),
        }
    return out


def test_evaluate_run_columns_and_rows(run_files):
    d, _, _ = run_files
    metrics = evaluate_run(d / "plants.csv", d / "measurements.csv", d / "out", n_boot=0, report=False)
    assert tuple(metrics.columns[:8]) == CONTRACT_COLUMNS
    assert list(zip(metrics["trait"], metrics["interval"], strict=True)) == [
        ("diameter", "overall"), ("diameter", "<170"), ("diameter", "170-220"), ("diameter", ">220"),
        ("thickness", "overall"), ("thickness", "<28"), ("thickness", "28-40"), ("thickness", ">40"),
    ]


@pytest.mark.parametrize(("trait", "edges"), [("diameter", (170, 220)), ("thickness", (28, 40))])
def test_evaluate_run_numbers_equal_independent_computation(run_files, trait, edges):
    d, meas, plants = run_files
    evaluate_run(d / "plants.csv", d / "measurements.csv", d / "out", n_boot=0, report=False)
    written = pd.read_csv(d / "out" / "metrics.csv")
    expected = _independent(meas, plants, trait, edges)
    for interval, row in expected.items():
        got = written[(written["trait"] == trait) & (written["interval"] == interval)].iloc[0]
        assert got["n"] == row["n"], interval
        for k in ("r2", "mae", "rmse", "bias", "mape"):
            assert got[k] == pytest.approx(row[k], rel=1e-9), (interval, k)


def test_evaluate_run_failed_plant_left_out(run_files):
    d, _, _ = run_files
    metrics = evaluate_run(d / "plants.csv", d / "measurements.csv", d / "out", n_boot=0, report=False)
    n = metrics.set_index(["trait", "interval"])["n"]
    assert (n["diameter", "overall"], n["thickness", "overall"]) == (40, 39)


def test_evaluate_run_interval_counts_sum_to_overall(run_files):
    d, _, _ = run_files
    metrics = evaluate_run(d / "plants.csv", d / "measurements.csv", d / "out", n_boot=0, report=False)
    for _, g in metrics.groupby("trait"):
        assert g.loc[g["interval"] != "overall", "n"].sum() == g.loc[g["interval"] == "overall", "n"].item()


def test_evaluate_run_custom_intervals(run_files):
    d, _, _ = run_files
    metrics = evaluate_run(d / "plants.csv", d / "measurements.csv", d / "out", n_boot=0, report=False,
                           intervals={"diameter": [200]})
    assert metrics.loc[metrics["trait"] == "diameter", "interval"].tolist() == ["overall", "<200", ">=200"]


def test_evaluate_run_bootstrap_columns_bracket_estimate(run_files):
    d, _, _ = run_files
    metrics = evaluate_run(d / "plants.csv", d / "measurements.csv", d / "out", n_boot=200, report=False)
    row = metrics.iloc[0]
    assert row["rmse_ci_low"] < row["rmse"] < row["rmse_ci_high"]


def test_evaluate_run_writes_side_files(run_files):
    d, _, _ = run_files
    evaluate_run(d / "plants.csv", d / "measurements.csv", d / "out", n_boot=0, report=False,
                 truth_csv=d / "truth.csv")
    names = {p.name for p in (d / "out").iterdir()}
    assert {"metrics.csv", "pairs.csv", "metrics_views.csv", "metrics_truth.csv", "evaluate.json"} <= names
    assert json.loads((d / "out" / "evaluate.json").read_text())["n_boot"] == 0


def test_evaluate_run_truth_metrics_use_truth(run_files):
    d, _, plants = run_files
    evaluate_run(d / "plants.csv", d / "measurements.csv", d / "out", n_boot=0, report=False,
                 truth_csv=d / "truth.csv")
    truth = pd.read_csv(d / "truth.csv")
    got = pd.read_csv(d / "out" / "metrics_truth.csv").iloc[0]
    assert got["rmse"] == pytest.approx(skm.root_mean_squared_error(truth["diameter_mm"], plants["diameter_mm"]))


def test_evaluate_run_missing_plants_csv_raises(run_files):
    d, _, _ = run_files
    with pytest.raises(DataFileError, match="not found"):
        evaluate_run(d / "nope.csv", d / "measurements.csv", d / "out")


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


def test_evaluate_run_writes_report_with_view_table(run_files):
    d, _, _ = run_files
    evaluate_run(d / "plants.csv", d / "measurements.csv", d / "out", n_boot=0, truth_csv=d / "truth.csv")
    text = (d / "out" / "report.html").read_text(encoding="utf-8")
    assert "Diameter by view" in text and "exact synthetic values" in text and 'id="fig-thickness-residuals-3d"' in text
