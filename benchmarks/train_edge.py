"""Train the single-task disc-edge model in one command, on a GPU when there is one.

Usage::

    .venv/bin/python benchmarks/train_edge.py --out runs/edge_gpu [--device cuda] [--crops 100000]
        [--render-workers 16] [--loader-workers 8] [--batch 64] [--imgsz 320] [--epochs 60]
        [--max-batches 250] [--lr0 0.001] [--seed 5000] [--init sunkit/weights/mbla-yolo.pt | none]
        [--model-scale n|s|m] [--time-budget-min 4] [--score-plants 120 [--score-seed 777]
        [--score-baseline]]

Steps, each skipped when its output exists (a killed run goes on where it stopped):

1. the crop stream: ``--crops`` side-view zoom crops of seed ``--seed`` (thin rims over-represented)
   rendered by ``--render-workers`` CPU processes into ``OUT/crops`` (``sunkit synth-crops``);
2. training: the recipe ``benchmarks/recipes/edge.learning_curve.train.yaml`` with these settings,
   on ``--device`` (``cuda`` uses mixed precision, ``TrainConfig.amp``) with ``--loader-workers``
   data-loading processes, resumed from ``OUT/train/last.pt``;
3. the export ``OUT/edge.pt`` (the last epoch's EMA weights) for ``PredictConfig.edge_weights`` /
   ``sunkit segment --edge-weights``;
4. with ``--score-plants N``: ``N`` held-out plants of seed ``--score-seed`` rendered by the same
   workers into ``OUT/score_sSEED`` (seed 777 and 120 plants give the bytes of the learning curve's
   ``data/lc_eval/tune_s777``), and ``edge_learning_curve.py eval`` of the new model on their side
   views into ``OUT/score_new``; ``--score-baseline`` also scores the shipped edge model there, in
   the same run (``OUT/score_shipped``). The summaries join ``OUT/train_edge.json``.

``--data CSV`` skips step 1 and trains on a crop set made elsewhere. ``--time-budget-min`` fixes the
epoch count after the first epoch so that training fits that many minutes
(``TrainConfig.time_budget_min``; the learning-rate schedule is stretched to the count it fixes).

A GPU machine with PyTorch but without open3d (a stock CUDA container) renders nothing: steps 1 and
4 need open3d's ray caster. There the crops come packed from a machine that has it
(``benchmarks/pack_crops.py``: small enough to travel with the repository), the run is ``--data
PACK/samples.csv --time-budget-min M``, and the weights are scored where the environment is whole
(``benchmarks/segmentation.md``, "The accelerator run on a machine without open3d"). On a machine
with the whole environment the script does every step itself.

``--model-scale s --init none`` trains a wider edge model from scratch (no wider weights exist to
start from): the capacity axis that one CPU core cannot reach (``benchmarks/segmentation.md``,
"can it fit 200 crops?").

Score it with ``benchmarks/edge_learning_curve.py eval data/lc_eval/tune_s777 --out DIR --edge
OUT/edge.pt``. ``--device cpu`` with tiny settings runs the same steps on a laptop (the test does).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parents[1]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--device", default="cuda")
    p.add_argument("--crops", type=int, default=100_000)
    p.add_argument("--seed", type=int, default=5000)
    p.add_argument("--thick-keep", type=float, default=0.6)
    p.add_argument("--render-workers", type=int, default=16)
    p.add_argument("--loader-workers", type=int, default=8)
    p.add_argument("--threads", type=int, default=4)
    p.add_argument("--batch", type=int, default=64)
    p.add_argument("--imgsz", type=int, default=320)
    p.add_argument("--epochs", type=int, default=60)
    p.add_argument("--max-batches", type=int, default=250)
    p.add_argument("--lr0", type=float, default=1e-3)
    p.add_argument("--init", default=str(ROOT / "sunkit" / "weights" / "mbla-yolo.pt"),
                   help="weights whose edge-class row starts the model, or 'none' (from scratch)")
    p.add_argument("--model-scale", default=None, choices=["n", "s", "m"],
                   help="the model's width and depth (default: the recipe's, n)")
    p.add_argument("--recipe", type=Path, default=ROOT / "benchmarks" / "recipes" / "edge.learning_curve.train.yaml")
    p.add_argument("--data", type=Path, default=None,
                   help="train on this crop set's samples.csv (e.g. a benchmarks/pack_crops.py pack) instead of rendering")
    p.add_argument("--time-budget-min", type=float, default=None,
                   help="fit the epoch count to this many minutes of training after the first epoch")
    p.add_argument("--score-plants", type=int, default=0, help="held-out plants to render and score on (0 = none)")
    p.add_argument("--score-seed", type=int, default=777)
    p.add_argument("--score-baseline", action="store_true", help="also score the shipped edge model")
    ns = p.parse_args(argv)
    if ns.time_budget_min is not None and not ns.time_budget_min > 0:
        p.error(f"--time-budget-min must be > 0, got {ns.time_budget_min}")
    if ns.score_plants < 0:
        p.error(f"--score-plants must be >= 0, got {ns.score_plants}")

    from sunkit.seg.train import train
    from sunkit.seg.train_config import TrainConfig
    from sunkit.seg.weights import export_weights

    out = ns.out
    times = {}
    if ns.data is not None:  # a crop set made elsewhere (a machine without open3d renders none)
        if not ns.data.is_file():
            p.error(f"--data {ns.data}: no such manifest")
        csv = ns.data
    else:
        from sunkit.synth.crops import CropSpec, write_crop_set  # the renderer needs open3d

        t = time.perf_counter()
        csv = write_crop_set(out / "crops", ns.crops, CropSpec(seed=ns.seed, thick_keep=ns.thick_keep),
                             workers=ns.render_workers, progress=False)
        times["render_s"] = round(time.perf_counter() - t, 1)
    run = out / "train"
    weights = out / "edge.pt"
    if not weights.is_file():
        cfg = TrainConfig.from_yaml(ns.recipe).replace(
            data=str(csv), out=str(run), device=ns.device, amp=ns.device.startswith("cuda"),
            workers=ns.loader_workers, threads=ns.threads, batch=ns.batch, nbs=ns.batch, imgsz=ns.imgsz,
            epochs=ns.epochs, max_batches=ns.max_batches, lr0=ns.lr0, resume=(run / "last.pt").is_file(),
            time_budget_min=ns.time_budget_min, **_start(ns.init, ns.model_scale),
        )
        t = time.perf_counter()
        train(cfg)
        times["train_s"] = round(time.perf_counter() - t, 1)
        export_weights(run / "last.pt", weights, max_mb=64.0)  # an s-scale export is about 20 MiB
    scores = _score(ns, out, weights, times) if ns.score_plants else {}
    crops = ns.crops if ns.data is None else len(pd.read_csv(csv))
    summary = {"weights": str(weights), "crops": crops, "device": ns.device, **times, **scores}
    (out / "train_edge.json").write_text(json.dumps(summary, indent=2) + "\n")
    print(json.dumps(summary))
    return 0


def _score(ns: argparse.Namespace, out: Path, weights: Path, times: dict) -> dict:
    """Render the held-out plants (once) and score the new edge model (and the shipped one) on their
    side views; ``times`` gets the seconds each step took. Returns ``{"score_new": summary, ...}``."""
    sys.path.insert(0, str(ROOT / "benchmarks"))
    from edge_learning_curve import _eval

    from sunkit.seg.weights import DEFAULT_EDGE_WEIGHTS
    from sunkit.synth import generate_dataset

    data = out / f"score_s{ns.score_seed}"
    t = time.perf_counter()
    if not (data / "truth.csv").is_file():
        generate_dataset(data, n_plants=ns.score_plants, seed=ns.score_seed, progress=False,
                         workers=max(1, ns.render_workers))
    times["score_render_s"] = round(time.perf_counter() - t, 1)
    models = {"new": weights, **({"shipped": Path(DEFAULT_EDGE_WEIGHTS)} if ns.score_baseline else {})}
    scores = {}
    for name, pt in models.items():
        done = out / f"score_{name}" / "summary.json"
        if done.is_file():  # a run that is called again reads its scores back
            scores[f"score_{name}"] = json.loads(done.read_text())
            continue
        t = time.perf_counter()
        scores[f"score_{name}"] = _eval(data, out / f"score_{name}", pt, ns.threads, None)
        times[f"score_{name}_s"] = round(time.perf_counter() - t, 1)
    return scores


def _start(init: str, scale: str | None) -> dict:
    """The TrainConfig fields of where the model starts: ``init``'s weights (their edge row), or
    from scratch for ``init`` ``none``; and ``scale`` when given."""
    out: dict = {} if scale is None else {"model_scale": scale}
    if init.lower() == "none":
        return {**out, "init_weights": None, "init_classes": None}
    return {**out, "init_weights": init}


if __name__ == "__main__":
    sys.exit(main())
