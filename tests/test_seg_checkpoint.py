"""Run folder files: atomic checkpoints, the results log, provenance."""

import pytest
import torch

from sunkit.errors import ModelError
from sunkit.seg.checkpoint import (
    RunFiles,
    load_checkpoint,
    read_results,
    run_metadata,
    save_checkpoint,
    write_results,
)


def test_checkpoint_round_trip_and_missing_file(tmp_path):
    files = RunFiles(tmp_path / "run")
    assert files.root.is_dir() and files.last.name == "last.pt" and files.resolved.name == "resolved.yaml"
    save_checkpoint({"epoch": 3, "model": {"w": torch.ones(2)}}, files.last)
    back = load_checkpoint(files.last)
    assert back["epoch"] == 3 and torch.equal(back["model"]["w"], torch.ones(2))
    assert sorted(p.name for p in files.root.iterdir()) == ["last.pt"]  # no temporary file left
    with pytest.raises(ModelError, match="no checkpoint to resume from"):
        load_checkpoint(files.best)


def test_results_rows_up_to_an_epoch(tmp_path):
    path = tmp_path / "results.csv"
    assert read_results(path, up_to_epoch=5) == []
    write_results([{"epoch": e, "lr": 0.1 * e} for e in (1, 2, 3)], path)
    assert [r["epoch"] for r in read_results(path, up_to_epoch=2)] == [1, 2]


def test_run_metadata_keys():
    meta = run_metadata(torch.device("cpu"), 3)
    assert set(meta) == {"sunkit_version", "git_revision", "device", "torch_version"}
    assert "3 torch threads" in meta["device"]
