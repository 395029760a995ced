"""sunkit.evaluation.evaluate_run: the files it writes, and numbers equal to an independent numpy/sklearn computation."""

import json

import numpy as np
import pandas as pd
import pytest
from sklearn import metrics as skm
from test_stats_helpers import write_run_files

from sunkit.errors import DataFileError
from sunkit.evaluation import evaluate_run
from sunkit.stats import CONTRACT_COLUMNS


@pytest.fixture
def run_files(tmp_path):
    """A measurements.csv with repeats, a plants.csv with one failed thickness, and a truth.csv."""
    return write_run_files(tmp_path)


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


def test_evaluate_run_writes_report_with_view_table(run_files):
    d, _, _ = run_files
    evaluate_run(d / "plants.csv", d / "measurements.csv", d / "out", n_boot=0, truth_csv=d / "truth.csv")
    text = (d / "out" / "report.html").read_text(encoding="utf-8")
    assert "Diameter by view" in text and "exact synthetic values" in text and 'id="fig-thickness-residuals-3d"' in text
