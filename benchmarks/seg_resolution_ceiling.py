"""What the prototype resolution alone costs the measurement: a "perfect" model at several input sizes.

Usage::

    .venv/bin/python benchmarks/seg_resolution_ceiling.py DATA_DIR [--imgsz 320 640 960] [--out DIR] [--limit N]
        [--zoom | --zoom-only] [--hard]

For every capture a stand-in model outputs the ground truth as well as a YOLO-seg head can represent
it: one detection per class with the exact box, and prototype logits equal to the per-cell coverage
of the GT mask minus 1/2 on the 1/4-resolution grid of the letterboxed input. The real predictor
pipeline then runs unchanged (NMS, exact bilinear resampling to the original resolution, box crop,
threshold, polygons, ``sunkit segment`` files), followed by ``measure --masks labels`` and the
evaluation against ``truth.csv``. The result is the floor on the end-to-end error that comes from the
mask resolution at each input size, beside the error of measuring from the GT labels themselves.

With ``--hard`` each size also gets a stand-in whose logits are the hard target the trainer fits
(a cell is the instance's when at least half of it is covered, :func:`sunkit.seg.augment.format_targets`):
the floor of a model that fits its training target exactly. ``--zoom-only`` runs the two-pass
predictor alone.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import torch
import torch.nn.functional as F
from torch import nn

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))

from eval_segmentation import _full_res_iou, _measure_and_evaluate, _subset  # noqa: E402

from sunkit.batch import segment_samples  # noqa: E402
from sunkit.io import (  # noqa: E402
    LabelInstance,
    merge_fragments,
    rasterize_polygons,
    read_color,
    read_labels,
    read_samples,
)
from sunkit.seg.letterbox import letterbox_params  # noqa: E402
from sunkit.seg.predict import Predictor  # noqa: E402
from sunkit.seg.predict_config import PredictConfig  # noqa: E402


class GroundTruthModel(nn.Module):
    """Eval-mode stand-in returning the GT of the image set by :meth:`set_target` (see module docstring)."""

    def __init__(self, imgsz: int, hard: bool = False):
        super().__init__()
        self.imgsz = imgsz
        self.hard = hard
        self.dummy = nn.Parameter(torch.zeros(1))
        self.target = None

    def set_target(self, instances, shape):
        self.target = (instances, shape)

    def forward(self, x):
        instances, (h0, w0) = self.target
        _, _, h, w = x.shape
        _, ratio, (top, _, left, _) = letterbox_params((h0, w0), (self.imgsz, self.imgsz), auto=True)
        proto = torch.full((1, 32, h // 4, w // 4), -5.0)
        cols = []
        for cls, frags in merge_fragments(instances).items():
            polys = [i.polygon * [w0 * ratio[0], h0 * ratio[1]] + [left, top] for i in frags]
            m = rasterize_polygons(polys, h, w)
            cover = F.avg_pool2d(torch.from_numpy(m).float()[None, None], 4)[0, 0]
            if self.hard:  # the training target: a cell is the instance's when half of it is covered
                cover = (cover >= 0.5).float()
            proto[0, cls] = 10 * (cover - 0.5)
            pts = np.concatenate(polys)
            (x1, y1), (x2, y2) = pts.min(0), pts.max(0)
            col = torch.zeros(4 + 2 + 32)
            col[:4] = torch.tensor([(x1 + x2) / 2, (y1 + y2) / 2, x2 - x1, y2 - y1])
            col[4 + cls] = 0.9
            col[6 + cls] = 1.0
            cols.append(col)
        if not cols:
            cols.append(torch.zeros(4 + 2 + 32))
        return torch.stack(cols, 1)[None], proto


class GroundTruthPredictor(Predictor):
    """A :class:`Predictor` whose model is told the GT of each image (looked up by the image bytes).

    With ``zoom`` the second pass sees the crop's GT: the polygons mapped into the crop that
    :meth:`Predictor.zoom_window` chose from the first pass."""

    def __init__(self, samples_csv: Path, imgsz: int, zoom: bool = False, hard: bool = False):
        super().__init__(GroundTruthModel(imgsz, hard), PredictConfig(imgsz=imgsz, zoom=zoom, flip_tta=False, mask_threshold=0.5,
                                                                refiner=None, edge_weights=None))
        self.lookup = {}
        for r in read_samples(samples_csv).itertuples(index=False):
            if r.labels:
                key = hashlib.sha1(read_color(r.color).tobytes()).hexdigest()
                self.lookup[key] = read_labels(r.labels)
        self._instances = []

    def predict(self, color, *, view=None):
        self._instances = self.lookup.get(hashlib.sha1(color.tobytes()).hexdigest(), [])
        self.model.set_target(self._instances, color.shape[:2])
        return super().predict(color, view=view)

    def zoom_window(self, first, **where):
        window = super().zoom_window(first, **where)
        if window is not None:  # the crop of crop_square: side S, top-left pixel (x0, y0)
            (cx, cy), side = window
            s = max(1, int(round(side)))
            x0, y0 = int(round(cx - s / 2)), int(round(cy - s / 2))
            (h0, w0) = self.model.target[1]
            moved = [LabelInstance(i.cls, (i.polygon * [w0, h0] - [x0, y0]) / s) for i in self._instances]
            self.model.set_target(moved, (s, s))
        return window


def main(argv: list[str] | None = None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("data")
    p.add_argument("--imgsz", type=int, nargs="+", default=[320, 640, 960])
    p.add_argument("--out", default=str(ROOT / "runs" / "seg_resolution_ceiling"))
    p.add_argument("--limit", type=int, default=None)
    p.add_argument("--workers", type=int, default=1)
    p.add_argument("--zoom", action="store_true", help="also the two-pass (zoom) predictor at each size")
    p.add_argument("--zoom-only", action="store_true", help="only the two-pass predictor at each size")
    p.add_argument("--hard", action="store_true",
                   help="also a stand-in whose logits are the hard training target (a cell covered at least half)")
    ns = p.parse_args(argv)
    torch.set_num_threads(2)
    data, out = Path(ns.data), Path(ns.out)
    out.mkdir(parents=True, exist_ok=True)
    samples = _subset(data, out, ns.limit)
    plant_ids = set(pd.read_csv(samples, dtype={"plant_id": str})["plant_id"]) if ns.limit else None
    results = {"oracle_labels": _measure_and_evaluate(samples, data, out, "oracle", ns.workers, plant_ids)}
    for s in ns.imgsz:
        zooms = (True,) if ns.zoom_only else (False, True) if ns.zoom else (False,)
        for zoom, hard in [(z, h) for z in zooms for h in ((False, True) if ns.hard else (False,))]:
            tag = f"gt_model_{s}" + ("_zoom" if zoom else "") + ("_hard" if hard else "")
            pred = GroundTruthPredictor(samples, s, zoom=zoom, hard=hard)
            seg_csv = segment_samples(samples, out / f"segment_{tag[9:]}", predictor=pred, progress=False)
            res = _measure_and_evaluate(seg_csv, data, out, tag, ns.workers, plant_ids)
            res["full_res_iou"] = _full_res_iou(seg_csv, samples)
            results[tag] = res
    command = "python benchmarks/seg_resolution_ceiling.py " + " ".join(argv if argv is not None else sys.argv[1:])
    (out / "summary.json").write_text(json.dumps({**results, "command": command}, indent=2, default=str) + "\n")
    print("masks                 diameter MAPE %   thickness MAPE %   (vs truth)   failed views   mean IoU edge/side")
    for k, r in results.items():
        t = r.get("vs_truth", {})
        iou = r.get("full_res_iou", {}).get("disc_edge_side", {}).get("mean_iou")
        print(f"{k:20s} {t.get('diameter_mape', float('nan')):12.3f} {t.get('thickness_mape', float('nan')):16.3f}"
              f"   {r.get('views_failed')}/{r.get('views')}   {'' if iou is None else f'{iou:.3f}'}")
    return results


if __name__ == "__main__":
    main()
