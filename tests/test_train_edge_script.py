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


# what a stock CUDA container lacks: the script must train from a pack without them
_BLOCK = ("import importlib.abc, runpy, sys\n"
          "class _No(importlib.abc.MetaPathFinder):\n"
          "    def find_spec(self, name, path, target=None):\n"
          "        if name.split('.')[0] in ('open3d', 'pyvista', 'plotly', 'dask', 'distributed', 'pycocotools'):\n"
          "            raise ImportError('not on this machine: ' + name)\n"
          "sys.meta_path.insert(0, _No())\n"
          "sys.argv = sys.argv[1:]\n"
          "runpy.run_path(sys.argv[0], run_name='__main__')\n")


@pytest.mark.slow
def test_a_packed_crop_set_fits_its_budget_and_trains_without_open3d(tmp_path):
    sys.path.insert(0, str(ROOT / "benchmarks"))
    from pack_crops import pack_crops

    from sunkit.io import read_color, read_samples
    from sunkit.synth.crops import CropSpec, write_crop_set

    src = write_crop_set(tmp_path / "crops", 4, CropSpec(seed=3), progress=False).parent
    one = pack_crops(src, tmp_path / "one", max_mib=0.02)  # about one crop's JPEG
    assert 1 <= one["rows"] < 4 and one["bytes"] <= 0.02 * 2**20 + 4096
    info = pack_crops(src, tmp_path / "pack", max_mib=5, imgsz=64)
    assert info["rows"] == info["rows_source"] == 4
    packed, orig = read_samples(tmp_path / "pack" / "samples.csv"), read_samples(src / "samples.csv")
    assert list(packed["plant_id"]) == list(orig["plant_id"])
    for (_, a), (_, b) in zip(packed.iterrows(), orig.iterrows(), strict=True):
        assert max(read_color(a["color"]).shape[:2]) <= 64
        assert Path(a["labels"]).read_text() == Path(b["labels"]).read_text()
    with pytest.raises(SystemExit, match="already holds a pack"):
        pack_crops(src, tmp_path / "pack")
    with pytest.raises(SystemExit, match="not one crop"):
        pack_crops(src, tmp_path / "none", max_mib=1e-4)

    out = tmp_path / "e"
    cmd = [sys.executable, "-c", _BLOCK, str(ROOT / "benchmarks" / "train_edge.py"), "--out", str(out),
           "--device", "cpu", "--data", str(tmp_path / "pack" / "samples.csv"), "--loader-workers", "0",
           "--threads", "1", "--batch", "2", "--imgsz", "64", "--epochs", "1", "--max-batches", "2"]
    subprocess.run(cmd, check=True, capture_output=True, timeout=600)
    summary = json.loads((out / "train_edge.json").read_text())
    assert summary["crops"] == 4 and "render_s" not in summary and (out / "edge.pt").is_file()
    assert not (out / "crops").exists()
    render = subprocess.run([*cmd[:cmd.index("--data")], "--crops", "2", *cmd[cmd.index("--data") + 2:]],
                            capture_output=True, text=True, timeout=600)
    assert render.returncode != 0 and "not on this machine: open3d" in render.stderr
