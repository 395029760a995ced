"""``sunkit refine``: the edge refiner's commands."""

import json

import numpy as np
from typer.testing import CliRunner

from sunkit.cli import app

runner = CliRunner()


def test_refine_commands_are_registered():
    res = runner.invoke(app, ["refine", "--help"])
    assert res.exit_code == 0 and "cache" in res.output and "train" in res.output


def test_refine_train_writes_a_refiner_and_echoes_the_last_epoch(tmp_path):
    from sunkit.seg.refine import load_refiner

    rng = np.random.default_rng(0)
    n, size = 8, 32
    np.savez(tmp_path / "c.npz", x=rng.integers(0, 255, (n, 5, size, size)).astype(np.uint8),
             y=rng.integers(0, 255, (n, 2, size, size)).astype(np.uint8),
             plant_id=np.array([f"p{i}" for i in range(n)]), view=np.array(["side"] * n),
             crop_px=np.full(n, size), weights="none")
    res = runner.invoke(app, ["refine", "train", str(tmp_path / "c.npz"), "--out", str(tmp_path / "r.pt"),
                              "--epochs", "1", "--width", "4", "--batch", "4"])
    assert res.exit_code == 0, res.output
    assert json.loads(res.output.strip().splitlines()[-1])["epoch"] == 1
    assert load_refiner(tmp_path / "r.pt").meta["caches"] == [str(tmp_path / "c.npz")]
    bad = runner.invoke(app, ["refine", "train", str(tmp_path / "c.npz"), "--out", str(tmp_path / "x.pt"),
                              "--epochs", "1", "--dice", "bogus"])
    assert bad.exit_code == 2 and "dice" in bad.output
