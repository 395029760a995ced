"""A training run's folder on disk: checkpoints, the per-epoch log, and the provenance they carry.

A run folder holds ``last.pt`` (every epoch), ``best.pt`` (the best validation fitness),
``results.csv`` (one row per epoch), ``config.yaml`` and ``resolved.yaml``.  Every file is written
to a temporary name and moved into place, so a run killed at any moment leaves a readable folder.

A checkpoint is a ``torch.save`` of a plain dict (loadable with ``weights_only=True``):

=================  =====================================================================
key                meaning
=================  =====================================================================
``epoch``          epochs completed
``model``          the trained model's ``state_dict``; ``ema`` the EMA model's (exported)
``ema_updates``    EMA updates so far
``optimizer``      optimizer and ``scaler`` (mixed precision) states
``torch_rng``      torch's CPU generator state after the epoch
``best_fitness``   the best validation fitness so far (None without validation)
``metrics``        validation metrics of this epoch (``{}`` when none were computed)
``config``         the :class:`~sunkit.seg.train_config.TrainConfig` as a nested dict
``resolved``       the :class:`~sunkit.seg.resolved.ResolvedTraining` record as a dict
``wall_time_s``    training time so far (s)
``sunkit_version`` package version, ``git_revision``, ``device`` and ``torch_version``
=================  =====================================================================
"""

from __future__ import annotations

import os
import platform
from pathlib import Path

import pandas as pd
import torch

import sunkit
from sunkit.errors import ModelError
from sunkit.provenance import git_revision

__all__ = ["RunFiles", "save_checkpoint", "load_checkpoint", "run_metadata", "read_results", "write_results"]


class RunFiles:
    """Paths of a run folder's files.

    Parameters
    ----------
    out : path
        The run folder (created).
    """

    def __init__(self, out: str | Path):
        self.root = Path(out)
        self.root.mkdir(parents=True, exist_ok=True)
        self.last = self.root / "last.pt"
        self.best = self.root / "best.pt"
        self.results = self.root / "results.csv"
        self.config = self.root / "config.yaml"
        self.resolved = self.root / "resolved.yaml"


def save_checkpoint(checkpoint: dict, path: str | Path) -> Path:
    """``torch.save`` a checkpoint dict atomically; returns ``path``."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    torch.save(checkpoint, tmp)
    os.replace(tmp, path)
    return path


def load_checkpoint(path: str | Path) -> dict:
    """Load a checkpoint to resume from (CPU tensors).

    Raises
    ------
    ModelError
        No file at ``path``.
    """
    path = Path(path)
    if not path.is_file():
        raise ModelError(f"{path}: no checkpoint to resume from; train without resume first")
    return torch.load(path, map_location="cpu", weights_only=True)


def run_metadata(device: torch.device, threads: int) -> dict:
    """Provenance stored in every checkpoint: ``sunkit_version``, ``git_revision``, ``device``, ``torch_version``."""
    rev = git_revision()
    revision = "unknown" if rev is None else rev["revision"] + ("-dirty" if rev.get("dirty") else "")
    return {
        "sunkit_version": sunkit.__version__,
        "git_revision": revision,
        "device": _device_description(device, threads),
        "torch_version": str(torch.__version__),
    }


def _device_description(device: torch.device, threads: int) -> str:
    if device.type == "cuda":
        return f"{torch.cuda.get_device_name(device)} (torch {torch.__version__})"
    return f"cpu {platform.processor() or platform.machine()} ({threads} torch threads, torch {torch.__version__})"


def read_results(path: str | Path, *, up_to_epoch: int) -> list[dict]:
    """The rows of ``results.csv`` up to and including ``up_to_epoch`` (``[]`` without the file)."""
    path = Path(path)
    if not path.is_file():
        return []
    return [r for r in pd.read_csv(path).to_dict("records") if int(r["epoch"]) <= up_to_epoch]


def write_results(rows: list[dict], path: str | Path) -> Path:
    """Write the per-epoch rows as ``results.csv`` (atomically); returns ``path``."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    pd.DataFrame(rows).to_csv(tmp, index=False)
    os.replace(tmp, path)
    return path
