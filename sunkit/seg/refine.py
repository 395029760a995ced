"""Second-stage disc-edge refiner on the zoom crop (a sunkit addition; not in the paper).

The rim thickness is the extent of the disc-edge mask, and the MBLA-YOLO edge mask is its weak
point: it counts petals or the back of the head as band, and it misses band seen between petals
(``benchmarks/seg_tuning.md``). :class:`EdgeRefiner` is a small U-Net that looks again at the
zoom crop of :class:`sunkit.seg.predict.Predictor` at a finer grid than the prototypes and
corrects the model's edge probabilities:

- input ``[B, 5, R, R]``: the crop's RGB scaled to [0, 1], then the model's disc-surface and
  disc-edge mask probabilities (flip-fused, 0 outside each box), all resized to ``R x R``;
- output ``[B, 1, R, R]``: edge logits, the logit of the model's edge probability (clipped to
  [0.02, 0.98]) plus a learned correction (the last layer starts at zero, so an untrained refiner
  returns the model's mask at probability 0.5).

It is trained by *stacking*: on scenes the segmentation model never saw, on the model's own
probabilities (:func:`build_cache`), so it learns to correct the model's errors on new data and not
the cleaner output the model gives on its training images. In :meth:`EdgeRefiner.apply` the refined
probability, resized back to the crop, replaces the mask of the best disc-edge detection (its
score stays the model's). Everything else of the prediction is unchanged.

Measured (``benchmarks/seg_tuning.md``, session 7): a refiner trained for overlap raises the
benchmark card's disc-edge mask mAP50 from 0.418 to 0.555 but the end-to-end thickness MAPE from
15.1 % to 19.1 %, because it adds band pixels at the outer boundary that the band measurement
reads; one trained for precision (``fp_weight=0.75``) leaves the held-out thickness error about
where it was. Neither passed the rule fixed in advance, so none is shipped (no
:data:`sunkit.seg.predict.DEFAULT_REFINER` file) and the refiner is an opt-in.

Command line::

    python -m sunkit.seg.refine cache SAMPLES_CSV --out CACHE.npz [--weights W] [--size 192]
    python -m sunkit.seg.refine train CACHE.npz --out REFINER.pt [--epochs 30] [--threads 2]
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import os
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from sunkit.errors import DataFileError, LabelError, ModelError, ValidationError

__all__ = [
    "EDGE",
    "SURFACE",
    "EdgeRefiner",
    "build_cache",
    "load_refiner",
    "refiner_input",
    "save_refiner",
    "train_refiner",
]

logger = logging.getLogger(__name__)

SURFACE, EDGE = 0, 1
#: The model's edge probability is clipped to [_PRIOR_EPS, 1 - _PRIOR_EPS] before its logit is the
#: refiner's starting point (+-3.9), so that a correction of a few logits can overturn it.
_PRIOR_EPS = 0.02


def _block(c_in: int, c_out: int, *, stride: int = 1, dilation: int = 1) -> nn.Sequential:
    return nn.Sequential(
        nn.Conv2d(c_in, c_out, 3, stride, padding=dilation, dilation=dilation, bias=False),
        nn.BatchNorm2d(c_out),
        nn.SiLU(inplace=True),
    )


class EdgeRefiner(nn.Module):
    """U-Net that corrects the disc-edge mask on the zoom crop (module docstring).

    Parameters
    ----------
    width : int
        Channels of the full-resolution level (doubled at each of the first three downsamplings).
    size : int
        Side ``R`` (px) the crop is resized to.
    threshold : float
        Probability above which a refined pixel is disc edge.
    """

    def __init__(self, width: int = 12, size: int = 192, threshold: float = 0.5) -> None:
        super().__init__()
        if size % 16 or size < 32:
            raise ValidationError(f"size: expected a multiple of 16 >= 32, got {size!r}")
        if not 0.0 < threshold < 1.0:
            raise ValidationError(f"threshold: expected a probability in (0, 1), got {threshold!r}")
        w = int(width)
        self.width, self.size, self.threshold = w, int(size), float(threshold)
        self.meta: dict = {}  # training record (load_refiner fills it)
        self.source: str | None = None  # the file it was loaded from
        self.stem = _block(5, w)
        self.down = nn.ModuleList([
            nn.Sequential(_block(w, 2 * w, stride=2), _block(2 * w, 2 * w)),
            nn.Sequential(_block(2 * w, 4 * w, stride=2), _block(4 * w, 4 * w)),
            nn.Sequential(_block(4 * w, 8 * w, stride=2), _block(8 * w, 8 * w, dilation=2)),
            nn.Sequential(_block(8 * w, 8 * w, stride=2), _block(8 * w, 8 * w, dilation=2)),
        ])
        self.up = nn.ModuleList([
            _block(16 * w, 4 * w),  # R/8: bottleneck up + level 3
            _block(8 * w, 2 * w),  # R/4
            _block(4 * w, w),  # R/2
            _block(2 * w, w),  # R
        ])
        self.head = nn.Conv2d(w, 1, 1)
        nn.init.zeros_(self.head.weight)
        nn.init.zeros_(self.head.bias)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """``[B, 5, R, R]`` (RGB in [0, 1], surface and edge probabilities) -> ``[B, 1, R, R]`` edge logits."""
        prior = torch.logit(x[:, 4:5].clamp(_PRIOR_EPS, 1 - _PRIOR_EPS))
        skips = [self.stem(x)]
        for d in self.down:
            skips.append(d(skips[-1]))
        y = skips.pop()
        for u in self.up:
            s = skips.pop()
            y = u(torch.cat([F.interpolate(y, size=s.shape[-2:], mode="bilinear", align_corners=False), s], 1))
        return prior + self.head(y)

    @torch.inference_mode()
    def refine_logits(self, crop: np.ndarray, probs: dict[int, np.ndarray]) -> np.ndarray | None:
        """Refined disc-edge logits on the crop.

        Parameters
        ----------
        crop : (S, S, 3) uint8
            The zoom crop (RGB).
        probs : dict of int to (S, S) float32
            The model's mask probabilities per class (:attr:`CropPrediction.probs`).

        Returns
        -------
        (S, S) float32 or None
            Logits resized bilinearly to the crop; None when the model found no disc edge.
        """
        if EDGE not in probs:
            return None
        self.eval()
        x = refiner_input(crop, probs, self.size)
        dev = next(self.parameters()).device
        logit = self(torch.from_numpy(x[None]).to(dev).float())[0, 0].float().cpu().numpy()
        return _resize(logit, crop.shape[:2]).astype(np.float32)

    def apply(self, crop: np.ndarray, result, probs: dict[int, np.ndarray]):
        """Replace the mask of ``result``'s best disc-edge detection by the refined one.

        Parameters
        ----------
        crop : (S, S, 3) uint8
        result : SegResult
            The crop's detections (crop pixels).
        probs : dict of int to (S, S) float32
            The model's mask probabilities per class.

        Returns
        -------
        SegResult
            ``result`` with that detection's mask and box from the refined probabilities (the
            detection dropped if nothing is left); unchanged when there is no disc edge.
        """
        from sunkit.seg.predict import _result

        idx = np.flatnonzero(result.classes == EDGE)
        logit = self.refine_logits(crop, probs)
        if logit is None or len(idx) == 0:
            return result
        k = int(idx[0])
        mask = logit > math.log(self.threshold / (1 - self.threshold))
        inst = result.instance_masks.copy()
        boxes = result.boxes.copy()
        keep = np.ones(len(result.scores), bool)
        if mask.any():
            inst[k] = mask
            rows, cols = np.flatnonzero(mask.any(1)), np.flatnonzero(mask.any(0))
            boxes[k] = [cols[0], rows[0], cols[-1] + 1, rows[-1] + 1]
        else:
            keep[k] = False
        return _result(inst[keep], boxes[keep], result.scores[keep], result.classes[keep],
                       result.masks.shape[0], result.merge)


def _resize(a: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """Resize a 2-D or (H, W, C) array to ``shape`` (H, W): area averaging when shrinking, bilinear
    when enlarging."""
    import cv2

    h, w = shape
    if a.shape[:2] == (h, w):
        return a
    shrink = a.shape[0] > h
    interp = cv2.INTER_AREA if shrink else cv2.INTER_LINEAR
    return cv2.resize(a, (w, h), interpolation=interp)


def refiner_input(crop: np.ndarray, probs: dict[int, np.ndarray], size: int) -> np.ndarray:
    """The refiner's input for one crop.

    Parameters
    ----------
    crop : (S, S, 3) uint8
        RGB crop.
    probs : dict of int to (S, S) float32
        Model mask probabilities per class; a missing class is all 0.
    size : int
        Side ``R`` of the refiner input.

    Returns
    -------
    (5, R, R) float32
        RGB in [0, 1], surface probability, edge probability.
    """
    crop = np.asarray(crop)
    if crop.ndim != 3 or crop.shape[2] != 3:
        raise ValidationError(f"crop: expected (S, S, 3) RGB, got {crop.shape}")
    s = crop.shape[:2]
    rgb = _resize(crop, (size, size)).astype(np.float32) / 255.0
    chans = [rgb.transpose(2, 0, 1)]
    for c in (SURFACE, EDGE):
        p = probs.get(c)
        p = np.zeros(s, np.float32) if p is None else np.asarray(p, np.float32)
        chans.append(_resize(p, (size, size))[None])
    return np.concatenate(chans, 0).astype(np.float32)


def save_refiner(model: EdgeRefiner, path: str | os.PathLike[str], meta: dict | None = None) -> Path:
    """Write a refiner (fp32 state, config and ``meta``) atomically to ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    payload = {
        "kind": "sunkit-edge-refiner",
        "config": {"width": model.width, "size": model.size, "threshold": model.threshold},
        "state": {k: v.detach().cpu().clone() for k, v in model.state_dict().items()},
        "meta": dict(meta or {}),
    }
    tmp = path.with_name(path.name + ".tmp")
    torch.save(payload, tmp)
    os.replace(tmp, path)
    return path


def load_refiner(path: str | os.PathLike[str], *, device: str = "cpu") -> EdgeRefiner:
    """Load a refiner written by :func:`save_refiner` (eval mode, BatchNorm kept).

    Raises
    ------
    ModelError
        The file is missing, unreadable or not a refiner.
    """
    path = Path(path)
    if not path.is_file():
        raise ModelError(f"{path}: refiner weights not found")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # torch raises many types for a corrupt file
        raise ModelError(f"{path}: cannot read refiner weights ({e})") from e
    if not isinstance(payload, dict) or payload.get("kind") != "sunkit-edge-refiner":
        raise ModelError(f"{path}: not a sunkit edge refiner (kind {payload.get('kind') if isinstance(payload, dict) else None!r})")
    model = EdgeRefiner(**payload["config"])
    try:
        model.load_state_dict(payload["state"])
    except RuntimeError as e:
        raise ModelError(f"{path}: refiner state does not fit its config ({e})") from e
    model.meta = payload.get("meta", {})
    model.source = str(path)
    return model.to(device).eval()


# ----------------------------------------------------------------------------- training data


def build_cache(
    samples_csv: str | os.PathLike[str],
    out: str | os.PathLike[str],
    *,
    weights: str | os.PathLike[str] | None = None,
    size: int = 192,
    threads: int | None = None,
    progress: bool = True,
) -> Path:
    """Run the deployed predictor (no refiner) on a labelled manifest and store refiner examples.

    For every capture whose first pass finds a head: the refiner input (:func:`refiner_input`) and
    the label coverage of both classes on the crop, resized to ``size``. Rows that cannot be read are
    skipped with a warning naming the row; the rest are kept.

    Parameters
    ----------
    samples_csv : path
        Manifest with a ``labels`` column (ground truth), on scenes the weights never trained on.
    out : path
        ``.npz`` written: ``x`` (N, 5, R, R) uint8 (value x 255), ``y`` (N, 2, R, R) uint8 coverage
        x 255, ``plant_id``, ``view``, ``crop_px`` (N,), ``weights`` and ``weights_sha256``.
    weights : path, optional
        Segmentation weights (default the shipped ones).
    size : int
        Side ``R``.
    threads : int, optional
        Torch CPU threads.

    Returns
    -------
    pathlib.Path
        ``out``.
    """
    from tqdm.auto import tqdm

    from sunkit.io import rasterize_labels, read_color, read_labels, read_samples
    from sunkit.provenance import hash_file
    from sunkit.seg.letterbox import crop_square
    from sunkit.seg.predict import DEFAULT_WEIGHTS, load_predictor

    if threads:
        torch.set_num_threads(int(threads))
    df = read_samples(samples_csv, strict=False)
    if "labels" not in df.columns:
        raise ValidationError(f"{samples_csv}: no labels column; the refiner trains on labelled scenes")
    weights = Path(DEFAULT_WEIGHTS if weights is None else weights)
    pred = load_predictor(weights)
    xs, ys, pids, views, sides = [], [], [], [], []
    for r in tqdm(list(df.itertuples(index=False)), desc="refiner cache", disable=not progress):
        if str(getattr(r, "row_error", "") or "") or not isinstance(r.labels, str) or not r.labels:
            logger.warning("row %s: skipped (no usable capture or labels)", r.row)
            continue
        try:
            color = read_color(r.color)
            lab = rasterize_labels(read_labels(r.labels, num_classes=2), *color.shape[:2], num_classes=2)
        except (DataFileError, LabelError) as e:
            logger.warning("row %s: skipped (%s)", r.row, e)
            continue
        cp = pred.predict_crop(color)
        if cp is None:
            logger.info("row %s: no head found by the first pass; nothing to cache", r.row)
            continue
        side = cp.crop.shape[0]
        x0, y0 = cp.origin
        centre = (x0 + side / 2, y0 + side / 2)
        y = np.stack([crop_square(lab[c].astype(np.float32), centre, side, color=0)[0] for c in (SURFACE, EDGE)])
        xs.append(np.round(refiner_input(cp.crop, cp.probs, size) * 255).astype(np.uint8))
        ys.append(np.round(np.stack([_resize(m, (size, size)) for m in y]) * 255).astype(np.uint8))
        pids.append(str(r.plant_id))
        views.append(str(r.view))
        sides.append(side)
    if not xs:
        raise ValidationError(f"{samples_csv}: no capture gave a crop; nothing to cache")
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.stem + ".tmp.npz")
    np.savez(tmp, x=np.stack(xs), y=np.stack(ys), plant_id=np.array(pids), view=np.array(views),
             crop_px=np.array(sides), weights=str(weights), weights_sha256=hash_file(weights))
    os.replace(tmp, out)
    return out


# ----------------------------------------------------------------------------- training


def _iou(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Per-sample IoU of two ``[B, R, R]`` bool masks (1 when both are empty)."""
    inter = (pred & target).flatten(1).sum(1).float()
    union = (pred | target).flatten(1).sum(1).float()
    return torch.where(union > 0, inter / union.clamp(min=1), torch.ones_like(union))


def _augment(x: torch.Tensor, y: torch.Tensor, gen: torch.Generator) -> tuple[torch.Tensor, torch.Tensor]:
    """Random left-right flip, brightness/contrast jitter of the RGB, and a random power on the
    model probabilities (so the refiner does not trust one calibration)."""
    b = x.shape[0]
    flip = torch.rand(b, generator=gen) < 0.5
    x = torch.where(flip[:, None, None, None], x.flip(-1), x)
    y = torch.where(flip[:, None, None, None], y.flip(-1), y)
    gain = 0.8 + 0.4 * torch.rand(b, 1, 1, 1, generator=gen)
    bias = 0.1 * (torch.rand(b, 1, 1, 1, generator=gen) - 0.5)
    rgb = x[:, :3]
    mean = rgb.mean((1, 2, 3), keepdim=True)
    rgb = ((rgb - mean) * gain + mean + bias).clamp(0, 1)
    gamma = torch.exp(0.35 * (2 * torch.rand(b, 1, 1, 1, generator=gen) - 1))
    p = x[:, 3:].clamp(0, 1) ** gamma
    return torch.cat([rgb, p], 1), y


def _loss(logit: torch.Tensor, target: torch.Tensor, *, dice: str = "batch", fp_weight: float = 0.5) -> torch.Tensor:
    """BCE on the coverage plus a soft Tversky term, ``[B, 1, R, R]`` each.

    The Tversky index is ``TP / (TP + a FP + (1 - a) FN)`` with ``a = fp_weight``; 0.5 is the Dice
    overlap. A larger ``fp_weight`` asks for precision over recall: the band measurement tolerates
    missing band (it skips sectors) but not band painted onto petals or the back of the head.
    ``dice="batch"`` sums the overlap over the whole batch, so that a crop without disc edge (or with a
    sliver of a few pixels) is not rewarded for an empty prediction the way a per-crop term
    (``dice="sample"``) rewards it.
    """
    if not 0.0 < fp_weight < 1.0:
        raise ValidationError(f"fp_weight: expected a value in (0, 1), got {fp_weight!r}")
    bce = F.binary_cross_entropy_with_logits(logit, target)
    p = torch.sigmoid(logit).flatten(1)
    t = target.flatten(1)
    if dice not in ("batch", "sample"):
        raise ValidationError(f"dice: expected 'batch' or 'sample', got {dice!r}")
    dims = (1,) if dice == "sample" else (0, 1)  # per crop, or over the whole batch
    tp, fp, fn = (p * t).sum(dims), (p * (1 - t)).sum(dims), ((1 - p) * t).sum(dims)
    d = 1 - (tp + 0.5) / (tp + fp_weight * fp + (1.0 - fp_weight) * fn + 0.5)
    return bce + 0.5 * d.mean()


def train_refiner(
    cache: str | os.PathLike[str] | Sequence[str | os.PathLike[str]],
    out: str | os.PathLike[str],
    *,
    epochs: int = 30,
    batch: int = 16,
    lr: float = 2e-3,
    width: int = 12,
    val_fraction: float = 0.1,
    seed: int = 0,
    threads: int | None = None,
    prior_threshold: float = 0.6,
    dice: str = "batch",
    fp_weight: float = 0.5,
    log: str | os.PathLike[str] | None = None,
) -> dict:
    """Train an :class:`EdgeRefiner` on caches from :func:`build_cache` (AdamW, cosine decay).

    Plants are split into train and validation (``val_fraction``, seeded); each epoch logs the
    validation edge IoU at ``R`` (mean over the crops that show disc edge) of the model's mask (its
    probability above ``prior_threshold``, the deployed edge threshold) and of the refined mask. The last epoch is written to ``out``.

    Returns
    -------
    dict
        The last epoch's log row.
    """
    if threads:
        torch.set_num_threads(int(threads))
    caches = [cache] if isinstance(cache, str | os.PathLike) else list(cache)
    parts = [np.load(c) for c in caches]
    shas = {str(p["weights_sha256"]) if "weights_sha256" in p.files else None for p in parts}
    if len(shas) > 1:
        raise ValidationError(f"caches {', '.join(map(str, caches))}: built with different segmentation weights")
    weights_sha = shas.pop()
    x = np.concatenate([p["x"] for p in parts])
    y = np.concatenate([p["y"] for p in parts])
    pid = np.concatenate([[f"{i}:{v}" for v in p["plant_id"]] for i, p in enumerate(parts)])
    size = x.shape[-1]
    rng = np.random.default_rng(seed)
    plants = np.unique(pid)
    val_plants = set(rng.choice(plants, max(1, int(round(len(plants) * val_fraction))), replace=False))
    is_val = np.array([p in val_plants for p in pid])
    xt, yt = torch.from_numpy(x[~is_val]), torch.from_numpy(y[~is_val])
    xv, yv = torch.from_numpy(x[is_val]).float() / 255, torch.from_numpy(y[is_val, EDGE:EDGE + 1]).float() / 255
    torch.manual_seed(seed)
    gen = torch.Generator().manual_seed(seed)
    model = EdgeRefiner(width=width, size=size)
    opt = torch.optim.AdamW(model.parameters(), lr=lr, weight_decay=1e-4)
    n = len(xt)
    steps = epochs * math.ceil(n / batch)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=lr, total_steps=steps, pct_start=0.1)
    rows = []
    log_f = open(log, "a") if log else None
    try:
        for ep in range(epochs):
            model.train()
            t0 = time.perf_counter()
            order = torch.randperm(n, generator=gen)
            tot = 0.0
            for i in range(0, n, batch):
                idx = order[i:i + batch]
                xb, yb = _augment(xt[idx].float() / 255, yt[idx, EDGE:EDGE + 1].float() / 255, gen)
                loss = _loss(model(xb), yb, dice=dice, fp_weight=fp_weight)
                if not torch.isfinite(loss):
                    raise ModelError(f"refiner: non-finite loss at epoch {ep + 1}")
                opt.zero_grad(set_to_none=True)
                loss.backward()
                nn.utils.clip_grad_norm_(model.parameters(), 10.0)
                opt.step()
                sched.step()
                tot += float(loss.detach()) * len(idx)
            model.eval()
            with torch.inference_mode():
                lv = torch.cat([model(xv[i:i + 32]) for i in range(0, len(xv), 32)]) if len(xv) else torch.zeros(0, 1, size, size)
            tgt = yv[:, 0] > 0.5
            has = tgt.flatten(1).any(1)  # IoU over the crops that show some disc edge
            row = {
                "epoch": ep + 1,
                "train_loss": tot / n,
                "val_loss": float(_loss(lv, yv, dice=dice, fp_weight=fp_weight)) if len(xv) else float("nan"),
                "val_iou_model": float(_iou(xv[:, 4] > prior_threshold, tgt)[has].mean()) if has.any() else float("nan"),
                "val_iou_refined": float(_iou(lv[:, 0] > 0, tgt)[has].mean()) if has.any() else float("nan"),
                "epoch_s": time.perf_counter() - t0,
            }
            rows.append(row)
            msg = json.dumps({k: round(v, 4) if isinstance(v, float) else v for k, v in row.items()})
            logger.info(msg)
            if log_f:
                log_f.write(msg + "\n")
                log_f.flush()
    finally:
        if log_f:
            log_f.close()
    save_refiner(model, out, meta={"caches": [str(c) for c in caches], "weights_sha256": weights_sha,
                                   "epochs": epochs, "batch": batch, "lr": lr, "width": width, "dice": dice,
                                   "fp_weight": fp_weight,
                                   "seed": seed, "train_examples": int(n), "val_examples": int(len(xv)),
                                   "last": rows[-1]})
    return rows[-1]


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(prog="python -m sunkit.seg.refine", description="Build data for, and train, the edge refiner.")
    sub = p.add_subparsers(dest="cmd", required=True)
    c = sub.add_parser("cache", help="run the predictor on labelled scenes and store refiner examples")
    c.add_argument("samples_csv")
    c.add_argument("--out", required=True)
    c.add_argument("--weights")
    c.add_argument("--size", type=int, default=192)
    c.add_argument("--threads", type=int)
    t = sub.add_parser("train", help="train a refiner on one or more caches")
    t.add_argument("cache", nargs="+")
    t.add_argument("--out", required=True)
    t.add_argument("--epochs", type=int, default=30)
    t.add_argument("--batch", type=int, default=16)
    t.add_argument("--lr", type=float, default=2e-3)
    t.add_argument("--width", type=int, default=12)
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--dice", choices=("batch", "sample"), default="batch")
    t.add_argument("--fp-weight", type=float, default=0.5, help="Tversky weight of false positives (0.5: Dice)")
    t.add_argument("--threads", type=int)
    t.add_argument("--log")
    ns = p.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    if ns.cmd == "cache":
        print(build_cache(ns.samples_csv, ns.out, weights=ns.weights, size=ns.size, threads=ns.threads))
    else:
        print(json.dumps(train_refiner(ns.cache, ns.out, epochs=ns.epochs, batch=ns.batch, lr=ns.lr, width=ns.width,
                                       seed=ns.seed, threads=ns.threads, dice=ns.dice,
                                       fp_weight=ns.fp_weight, log=ns.log)))


if __name__ == "__main__":
    main()
