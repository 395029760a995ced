"""A new user's path, as the README shows it: one RealSense recording per view, then three commands
(import, import, measure) give plants.csv and report.html. No truth, no labels."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pyrealsense2 as rs
import pytest
from rs_recordings import record
from typer.testing import CliRunner

from sunkit.cli import app
from sunkit.io import read_capture, read_samples
from sunkit.seg.weights import DEFAULT_WEIGHTS
from sunkit.synth import generate_dataset

runner = CliRunner()


def _rs_intrinsics(intr):
    i = rs.intrinsics()
    i.width, i.height = intr.width, intr.height
    i.ppx, i.ppy, i.fx, i.fy = intr.cx, intr.cy, intr.fx, intr.fy
    i.model, i.coeffs = rs.distortion.none, [0.0] * 5
    return i


@pytest.mark.skipif(not DEFAULT_WEIGHTS.is_file(), reason="no shipped weights in this checkout")
def test_two_recordings_and_three_commands_give_plants_and_a_report(tmp_path):
    data = generate_dataset(tmp_path / "scene", n_plants=1, seed=11, camera="d435", progress=False)
    truth = pd.read_csv(tmp_path / "scene" / "truth.csv")
    rng = np.random.default_rng(0)
    recordings = {}
    for row in read_samples(data).itertuples():
        cap = read_capture(row.color, row.depth, row.intrinsics)
        depths = [np.where(cap.depth > 0, cap.depth.astype(int) + rng.integers(-1, 2, cap.depth.shape), 0)
                  .astype(np.uint16) for _ in range(5)]  # five frames, the sensor's noise differs
        intr = _rs_intrinsics(cap.intrinsics)
        recordings[row.view] = record(tmp_path / f"{row.view}.db3", [cap.color] * 5, depths, color_intr=intr,
                                      depth_intr=intr, depth_units=cap.intrinsics.depth_scale)
    my, out = tmp_path / "my", tmp_path / "runs" / "mine"
    for view in ("front", "side"):
        res = runner.invoke(app, ["import", "realsense", str(recordings[view]), "--out", str(my),
                                  "--plant-id", "017", "--view", view, "--frames", "3"])
        assert res.exit_code == 0, res.output
    res = runner.invoke(app, ["measure", str(my / "samples.csv"), "--out", str(out), "--quiet"])
    assert res.exit_code == 0, res.output
    views = pd.read_csv(out / "views.csv", dtype={"plant_id": str})
    plants = pd.read_csv(out / "plants.csv", dtype={"plant_id": str})
    assert len(views) == 6 and set(views["view_n_frames"]) == {3}
    assert plants["plant_id"].tolist() == ["017"] and plants["status"].iloc[0] == "ok"
    assert plants["diameter_mm"].iloc[0] == pytest.approx(truth["diameter_mm"].iloc[0], rel=0.05)
    assert (out / "report.html").is_file() and "017" in (out / "report.html").read_text()
