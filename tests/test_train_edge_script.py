"""benchmarks/train_edge.py, the one-command edge-model training, in miniature on the CPU.

It runs as a script (a subprocess), as a user runs it: render a few crops with two processes,
train one short epoch, export the weights, and a second call finds everything done.
"""

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_train_edge_script_runs_end_to_end_on_the_cpu(tmp_path):
    cmd = [sys.executable, str(ROOT / "benchmarks" / "train_edge.py"), "--out", str(tmp_path / "e"),
           "--device", "cpu", "--crops", "4", "--render-workers", "2", "--loader-workers", "0", "--threads", "1",
           "--batch", "2", "--imgsz", "64", "--epochs", "1", "--max-batches", "2"]
    subprocess.run(cmd, check=True, capture_output=True, timeout=600)
    summary = json.loads((tmp_path / "e" / "train_edge.json").read_text())
    assert (tmp_path / "e" / "edge.pt").is_file() and summary["device"] == "cpu" and "train_s" in summary

    from sunkit.seg.weights import read_weights_meta

    meta = read_weights_meta(tmp_path / "e" / "edge.pt")
    assert meta["classes"] == [1] and meta["imgsz"] == 64
    again = subprocess.run(cmd, check=True, capture_output=True, text=True, timeout=600)
    assert "train_s" not in json.loads(again.stdout.strip().splitlines()[-1])  # nothing left to train


@pytest.mark.slow
def test_train_edge_script_trains_a_wider_model_from_scratch(tmp_path):
    cmd = [sys.executable, str(ROOT / "benchmarks" / "train_edge.py"), "--out", str(tmp_path / "s"),
           "--device", "cpu", "--crops", "2", "--render-workers", "1", "--loader-workers", "0", "--threads", "1",
           "--batch", "2", "--imgsz", "64", "--epochs", "1", "--max-batches", "1", "--model-scale", "s",
           "--init", "none"]
    subprocess.run(cmd, check=True, capture_output=True, timeout=600)
    from sunkit.seg.weights import load_weights

    model, meta = load_weights(tmp_path / "s" / "edge.pt")
    assert meta["classes"] == [1]
    assert sum(p.numel() for p in model.parameters()) > 10_000_000  # the s width (n: 2.7 M)


@pytest.mark.slow
def test_train_edge_script_fits_a_time_budget_and_scores_held_out_plants(tmp_path):
    cmd = [sys.executable, str(ROOT / "benchmarks" / "train_edge.py"), "--out", str(tmp_path / "b"),
           "--device", "cpu", "--crops", "2", "--render-workers", "2", "--loader-workers", "0", "--threads", "1",
           "--batch", "2", "--imgsz", "64", "--epochs", "50", "--max-batches", "1", "--time-budget-min", "0.001",
           "--score-plants", "2", "--score-seed", "3", "--score-baseline"]
    subprocess.run(cmd, check=True, capture_output=True, timeout=900)
    summary = json.loads((tmp_path / "b" / "train_edge.json").read_text())
    # the first epoch outlasts a budget of 0.06 s: the schedule is fixed at one epoch, not fifty
    import pandas as pd

    assert len(pd.read_csv(tmp_path / "b" / "train" / "results.csv")) == 1
    assert (tmp_path / "b" / "score_s3" / "truth.csv").is_file()
    for name in ("score_new", "score_shipped"):
        assert summary[name]["side_views"] == 2, summary[name]
        assert (tmp_path / "b" / name / "summary.json").is_file()
    bad = subprocess.run([*cmd[:-7], "--time-budget-min", "0"], capture_output=True, text=True, timeout=300)
    assert bad.returncode != 0 and "--time-budget-min must be > 0" in bad.stderr
