"""Mask and box metrics of edge models on a crop set itself (how well they fit crops they trained on).

Usage::

    .venv/bin/python benchmarks/val_crops.py CROPS_CSV MODEL [MODEL ...] [--imgsz 320] [--threads 1]
        [--out RESULTS.json]

``MODEL`` is a weights file or a training checkpoint (``last.pt``: its EMA weights,
:func:`sunkit.seg.weights.load_weights`). Each is scored with :func:`sunkit.seg.val.validate` on
every labelled row of ``CROPS_CSV`` (any split) at ``--imgsz``, its classes those of its weights
(``[1]`` for a single-task edge model). Prints, and with ``--out`` writes, per model the
``mask_map50``, ``mask_map``, ``box_map50`` and the counts (``benchmarks/segmentation.md``, "can it
fit 200 crops it sees unchanged?").
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

KEYS = ("mask_map50", "mask_map", "mask_P", "mask_R", "box_map50", "n_images", "n_instances")


def score(crops_csv: Path, model_path: Path, *, imgsz: int = 320) -> dict:
    """:func:`sunkit.seg.val.validate` of one model on every labelled row of ``crops_csv``."""
    from sunkit.seg.val import validate
    from sunkit.seg.weights import load_weights

    model, meta = load_weights(model_path)
    res = validate(model, crops_csv, split=None, imgsz=imgsz, classes=meta.get("classes"))
    return {k: round(float(res[k]), 4) for k in KEYS}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("crops", type=Path)
    ap.add_argument("models", type=Path, nargs="+")
    ap.add_argument("--imgsz", type=int, default=320)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--out", type=Path, default=None)
    ns = ap.parse_args(argv)
    import torch

    torch.set_num_threads(ns.threads)
    for m in ns.models:
        if not m.is_file():
            ap.error(f"{m}: no such weights file or checkpoint")
    out = {str(m): score(ns.crops, m, imgsz=ns.imgsz) for m in ns.models}
    text = json.dumps(out, indent=2)
    if ns.out is not None:
        ns.out.parent.mkdir(parents=True, exist_ok=True)
        ns.out.write_text(text + "\n")
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
