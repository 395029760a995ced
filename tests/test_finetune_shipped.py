"""Fine-tuning the shipped weights on a lab's own labelled captures: ``sunkit train --init-weights shipped``."""

import pytest
import torch
import yaml
from seg_train_helpers import make_dataset
from typer.testing import CliRunner

from sunkit.cli import app
from sunkit.provenance import hash_file
from sunkit.seg.weights import DEFAULT_WEIGHTS, load_weights, resolve_weights

runner = CliRunner()


def test_shipped_names_resolve_to_the_shipped_files(tmp_path):
    assert resolve_weights("shipped") == DEFAULT_WEIGHTS
    assert resolve_weights(tmp_path / "w.pt") == tmp_path / "w.pt"


@pytest.mark.skipif(not DEFAULT_WEIGHTS.is_file(), reason="no shipped weights in this checkout")
def test_train_init_weights_shipped_fine_tunes_them_on_own_labels(tmp_path):
    data = make_dataset(tmp_path / "own", n=4, n_val=1)
    out, export = tmp_path / "run", tmp_path / "mine.pt"
    res = runner.invoke(app, ["train", "--data", str(data), "--init-weights", "shipped", "--epochs", "1",
                              "--imgsz", "64", "--batch", "2", "--max_batches", "1", "--val", "false",
                              "--workers", "0", "--lr0", "1e-4", "--out", str(out), "--export", str(export)])
    assert res.exit_code == 0, res.output
    resolved = yaml.safe_load((out / "resolved.yaml").read_text())
    assert resolved["init_weights_sha256"] == hash_file(DEFAULT_WEIGHTS)  # started from the shipped file
    tuned, meta = load_weights(export)
    shipped, _ = load_weights(DEFAULT_WEIGHTS)
    a, b = tuned.state_dict(), shipped.state_dict()
    diffs = [float((a[k].float() - b[k].float()).abs().max()) for k in b if b[k].is_floating_point()]
    assert max(diffs) > 0  # it trained
    conv = next(k for k in b if k.endswith("conv.weight"))
    rel = float((a[conv].float() - b[conv].float()).norm() / b[conv].float().norm())
    assert rel < 0.05  # one small step away from the shipped weights, not a fresh initialisation
    assert meta["num_classes"] == 2 and torch.equal(torch.tensor(meta["classes"]), torch.tensor([0, 1]))
