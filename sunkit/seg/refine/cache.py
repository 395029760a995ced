"""Training data of the edge refiner: the predictor's own zoom-crop probabilities on labelled scenes."""

from __future__ import annotations

import logging
import os
from pathlib import Path
from typing import Protocol

import numpy as np
import torch

from sunkit.errors import DataFileError, LabelError, ValidationError
from sunkit.seg.refine.model import EDGE, SURFACE, refiner_input, resize_map
from sunkit.seg.result import CropPrediction

__all__ = ["CropPredictor", "build_cache"]

logger = logging.getLogger(__name__)


class CropPredictor(Protocol):
    """What :func:`build_cache` asks of a predictor (:class:`sunkit.seg.predict.Predictor`)."""

    def predict_crop(self, color: np.ndarray) -> CropPrediction | None:
        """The zoom pass on an (H, W, 3) uint8 RGB image before any refiner; None without a head."""
        ...


def build_cache(
    samples_csv: str | os.PathLike[str],
    out: str | os.PathLike[str],
    predictor: CropPredictor,
    *,
    weights: str | os.PathLike[str],
    size: int = 192,
    threads: int | None = None,
    progress: bool = True,
) -> Path:
    """Run a predictor's zoom pass (before any refiner) on a labelled manifest and store refiner examples.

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
    predictor : CropPredictor
        The deployed predictor of ``weights`` (``load_predictor(weights)``); its
        :meth:`~sunkit.seg.predict.Predictor.predict_crop` gives the examples.
    weights : path
        The segmentation weights of ``predictor``, recorded in the cache with their SHA-256.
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

    if threads:
        torch.set_num_threads(int(threads))
    df = read_samples(samples_csv, strict=False)
    if "labels" not in df.columns:
        raise ValidationError(f"{samples_csv}: no labels column; the refiner trains on labelled scenes")
    weights = Path(weights)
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
        cp = predictor.predict_crop(color)
        if cp is None:
            logger.info("row %s: no head found by the first pass; nothing to cache", r.row)
            continue
        side = cp.crop.shape[0]
        x0, y0 = cp.origin
        centre = (x0 + side / 2, y0 + side / 2)
        y = np.stack([crop_square(lab[c].astype(np.float32), centre, side, color=0)[0] for c in (SURFACE, EDGE)])
        xs.append(np.round(refiner_input(cp.crop, cp.probs, size) * 255).astype(np.uint8))
        ys.append(np.round(np.stack([resize_map(m, (size, size)) for m in y]) * 255).astype(np.uint8))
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
