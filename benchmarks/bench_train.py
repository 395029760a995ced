"""Training throughput: images/s of ``sunkit train`` against a bare forward + backward of the same model.

Usage::

    .venv/bin/python benchmarks/bench_train.py DATA_CSV [--imgsz 320] [--batch 8] [--threads 2]
        [--batches 25] [--rounds 3] [--classes 1] [--out runs/bench_train]

Side by side in one process, interleaved ``--rounds`` times:

- **bare**: the model in train mode on random ``[batch, 3, imgsz, imgsz]`` tensors, a loss that sums
  the means of its outputs, ``backward`` and an AdamW step: what the arithmetic of a training step
  costs, nothing else;
- **trainer**: one epoch of :func:`sunkit.seg.train.train` of ``--batches`` batches on DATA_CSV
  (``split`` ``train`` rows; augmentation, target building, the YOLO loss with its assigner, the
  optimizer step and EMA included; no validation), its ``imgs_per_s`` from ``results.csv``.

The ratio trainer / bare of the time per image is what the trainer adds on top of the model (the
target is at most 1.3). Run it on an idle machine; the numbers are printed and written as JSON.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _bare(variant: str, nc: int, imgsz: int, batch: int, batches: int) -> float:
    """Images/s of a bare forward + backward + AdamW step."""
    import torch

    from sunkit.seg.model import build_model

    torch.manual_seed(0)
    model = build_model(variant, num_classes=nc).train()
    opt = torch.optim.AdamW(model.parameters(), lr=1e-4)
    x = torch.rand(batch, 3, imgsz, imgsz)

    def step():
        out = model(x)
        tensors = out if isinstance(out, list | tuple) else [out]
        flat = []
        for t in tensors:
            flat += list(t) if isinstance(t, list | tuple) else [t]
        loss = sum(t.float().mean() for t in flat)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()

    step()  # warm-up
    t = time.perf_counter()
    for _ in range(batches):
        step()
    return batches * batch / (time.perf_counter() - t)


def _trainer(data: Path, variant: str, classes: list[int] | None, imgsz: int, batch: int, batches: int,
             threads: int, out: Path) -> float:
    """Images/s of one epoch of the trainer (``results.csv``)."""
    import pandas as pd

    from sunkit.seg.train import train
    from sunkit.seg.train_config import TrainConfig

    cfg = TrainConfig.from_dict({
        "data": str(data), "variant": variant, "classes": classes, "imgsz": imgsz, "batch": batch, "nbs": batch,
        "epochs": 1, "max_batches": batches, "val": False, "workers": 0, "threads": threads, "progress": False,
        "out": str(out), "mosaic": 0.0, "close_mosaic": 0, "warmup_epochs": 0.0, "optimizer": "AdamW",
        "lr0": 1e-4, "cache": True,
    })
    train(cfg)
    return float(pd.read_csv(out / "results.csv")["imgs_per_s"].iloc[-1])


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("data", type=Path)
    p.add_argument("--variant", default="mbla-yolo")
    p.add_argument("--classes", type=int, nargs="*", default=[1], help="dataset classes to train (default: the edge)")
    p.add_argument("--imgsz", type=int, default=320)
    p.add_argument("--batch", type=int, default=8)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--batches", type=int, default=25)
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--out", type=Path, default=ROOT / "runs" / "bench_train")
    ns = p.parse_args(argv)
    import torch

    torch.set_num_threads(ns.threads)
    nc = len(ns.classes) if ns.classes else 2
    bare, trainer = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(ns.rounds):
            bare.append(_bare(ns.variant, nc, ns.imgsz, ns.batch, ns.batches))
            trainer.append(_trainer(ns.data, ns.variant, ns.classes or None, ns.imgsz, ns.batch, ns.batches,
                                    ns.threads, Path(tmp) / f"run{r}"))
            print(f"round {r + 1}: bare {bare[-1]:.2f} img/s, trainer {trainer[-1]:.2f} img/s", flush=True)
    result = {
        "command": " ".join(["python", "benchmarks/bench_train.py", *(argv if argv is not None else sys.argv[1:])]),
        "imgsz": ns.imgsz, "batch": ns.batch, "threads": ns.threads, "batches": ns.batches,
        "bare_imgs_per_s": [round(v, 3) for v in bare], "trainer_imgs_per_s": [round(v, 3) for v in trainer],
        "ratio_time_trainer_over_bare": round(statistics.median(bare) / statistics.median(trainer), 3),
    }
    ns.out.mkdir(parents=True, exist_ok=True)
    (ns.out / "bench_train.json").write_text(json.dumps(result, indent=2) + "\n")
    print(f"median: bare {statistics.median(bare):.2f} img/s, trainer {statistics.median(trainer):.2f} img/s; "
          f"trainer / bare time per image {result['ratio_time_trainer_over_bare']:.3f} (target <= 1.3)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
