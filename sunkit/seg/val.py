"""Validation of a segmentation model on a labelled split: box and mask P, R, mAP50, mAP50-95.

The procedure follows the reference validator:

- each image is resized so its long side is ``imgsz`` and, with ``rect`` (default), letterboxed
  without upscaling into its batch's shape (images sorted by aspect ratio; batch shape
  ``ceil(shape * imgsz / 32 + 0.5) * 32``), else into ``imgsz x imgsz``;
- the model runs in eval mode; NMS with ``conf=0.001``, ``iou=0.7``, ``max_det=300``, multi-label
  when the model has more than one class;
- predicted masks stay at prototype resolution (1/4 of the letterboxed input): ``coeffs · proto``,
  cropped to the 1/4-scaled box, thresholded at logit 0, no upsampling;
- ground truth: all fragments of one class in one capture are ONE instance; its polygons are mapped
  into the letterboxed frame and rasterised directly at 1/4 resolution (pixel centre inside), its box
  is the bounding box of all its fragments;
- matching in letterboxed coordinates, then :class:`sunkit.seg.metrics.MetricAccumulator`.
"""

from __future__ import annotations

import logging
import math
import os
from collections.abc import Sequence

import cv2
import numpy as np
import torch

from sunkit.errors import ModelError, ValidationError
from sunkit.io import (
    CLASS_NAMES,
    merge_fragments,
    rasterize_polygons,
    read_capture,
    read_color,
    read_intrinsics,
    read_labels,
    read_samples,
)
from sunkit.seg.depth_channel import pad_values, with_depth
from sunkit.seg.letterbox import letterbox
from sunkit.seg.masks import crop_to_boxes
from sunkit.seg.metrics import MetricAccumulator
from sunkit.seg.nms import non_max_suppression

__all__ = ["validate", "validate_predictor", "batch_shapes", "load_val_image"]

logger = logging.getLogger(__name__)

_STRIDE = 32


def batch_shapes(hw: np.ndarray, imgsz: int, batch: int, *, pad: float = 0.5) -> list[tuple[int, int]]:
    """Rectangular batch shapes of images already sorted by aspect ratio.

    Parameters
    ----------
    hw : (N, 2) int
        Image sizes ``(h, w)`` in the order they are batched.
    imgsz : int
        Long-side size in pixels.
    batch : int
        Batch size.
    pad : float
        Extra stride fraction (0.5 for validation).

    Returns
    -------
    list of (h, w), one per batch
    """
    ar = hw[:, 0] / hw[:, 1]
    shapes = []
    for start in range(0, len(hw), batch):
        a = ar[start : start + batch]
        mini, maxi = a.min(), a.max()
        shape = [1.0, 1.0]
        if maxi < 1:
            shape = [maxi, 1.0]
        elif mini > 1:
            shape = [1.0, 1.0 / mini]
        shapes.append(tuple(int(math.ceil(s * imgsz / _STRIDE + pad)) * _STRIDE for s in shape))
    return shapes


def load_val_image(color: np.ndarray, imgsz: int) -> np.ndarray:
    """Resize (H, W, 3) uint8 so its long side is ``imgsz`` (bilinear); unchanged when it already is."""
    h0, w0 = color.shape[:2]
    r = imgsz / max(h0, w0)
    if r == 1:
        return color
    return cv2.resize(color, (max(1, round(w0 * r)), max(1, round(h0 * r))), interpolation=cv2.INTER_LINEAR)


def _image_shape(row) -> tuple[int, int]:
    """(H, W) of a manifest row's capture, from its intrinsics JSON."""
    intr = read_intrinsics(row.intrinsics)
    return int(intr.height), int(intr.width)


def _targets(instances, shape0, ratio, pad, canvas_hw, class_ids):
    """GT of one image in letterboxed coordinates: boxes (n, 4), dataset classes (n,), 1/4 masks (n, h/4, w/4)."""
    h0, w0 = shape0
    hc, wc = canvas_hw
    hm, wm = hc // 4, wc // 4
    boxes, classes, masks = [], [], []
    scale = np.array([w0 * ratio[0], h0 * ratio[1]])
    offset = np.array(pad)
    for cls, frags in merge_fragments(instances).items():
        if cls not in class_ids:
            continue
        polys = [i.polygon * scale + offset for i in frags]
        pts = np.concatenate(polys)
        x1, y1 = np.clip(pts.min(0), 0, [wc, hc])
        x2, y2 = np.clip(pts.max(0), 0, [wc, hc])
        boxes.append([x1, y1, x2, y2])
        classes.append(cls)
        masks.append(rasterize_polygons([p / 4.0 for p in polys], hm, wm))
    if not boxes:
        return np.zeros((0, 4)), np.zeros(0, int), np.zeros((0, hm, wm), bool)
    return np.array(boxes, float), np.array(classes, int), np.stack(masks)


def _labelled_rows(samples_csv, split: str | None, max_images: int | None):
    """The labelled manifest rows of ``split`` (all when None), at most ``max_images`` of them."""
    df = read_samples(samples_csv)
    df = df[df["labels"] != ""]
    if split is not None:
        df = df[df["split"] == split]
    if max_images is not None:
        df = df.iloc[: int(max_images)]
    if len(df) == 0:
        raise ValidationError(f"{samples_csv}: no labelled rows with split {split!r} to validate on")
    return df


def _targets_full(instances, shape0, class_ids):
    """GT of one image at its original resolution: boxes (n, 4) px, dataset classes (n,), masks (n, H, W)."""
    h0, w0 = shape0
    boxes, classes, masks = [], [], []
    for cls, frags in merge_fragments(instances).items():
        if cls not in class_ids:
            continue
        polys = [i.polygon * [w0, h0] for i in frags]
        pts = np.concatenate(polys)
        boxes.append([*np.clip(pts.min(0), 0, [w0, h0]), *np.clip(pts.max(0), 0, [w0, h0])])
        classes.append(cls)
        masks.append(rasterize_polygons(polys, h0, w0))
    if not boxes:
        return np.zeros((0, 4)), np.zeros(0, int), np.zeros((0, h0, w0), bool)
    return np.array(boxes, float), np.array(classes, int), np.stack(masks)


def validate(
    model: torch.nn.Module,
    samples_csv: str | os.PathLike[str],
    *,
    split: str | None = "val",
    imgsz: int = 320,
    batch: int = 8,
    device: str | torch.device | None = "cpu",
    max_images: int | None = None,
    conf: float = 0.001,
    iou: float = 0.7,
    max_det: int = 300,
    classes: Sequence[int] | None = None,
    rect: bool = True,
    progress: bool = False,
) -> dict[str, float]:
    """Box and mask metrics of ``model`` on the labelled captures of one split.

    Parameters
    ----------
    model : torch.nn.Module
        Eval-mode forward ``[B, 3, h, w] -> (preds [B, 4+nc+32, A], proto [B, 32, h/4, w/4])``. It is
        switched to eval mode for the run and its previous mode is restored afterwards.
    samples_csv : path
        Manifest (data contract); rows with a blank ``labels`` column are skipped.
    split : str or None
        Rows whose ``split`` equals this; None takes every labelled row.
    imgsz : int
        Long-side size in pixels (multiple of 32).
    batch : int
        Images per forward pass.
    device : str, torch.device or None
        Where to run; the model is moved there. None keeps the model where it is.
    max_images : int, optional
        Use only the first ``max_images`` rows of the split (manifest order).
    conf, iou, max_det
        NMS settings (0.001, 0.7, 300 as in the reference validation).
    classes : sequence of int, optional
        Dataset class of each model output class (``[1]`` for an edge-only model); default
        ``0 .. nc-1``. GT of other dataset classes is ignored.
    rect : bool
        Rectangular batches (reference behaviour); False letterboxes every image to a square.
    progress : bool
        Show a progress bar.

    Returns
    -------
    dict of float
        ``box_P, box_R, box_map50, box_map, mask_P, mask_R, mask_map50, mask_map`` (means over the
        classes that have GT), ``n_images``, ``n_instances``, and per class
        ``{box,mask}_{P,R,map50,map}_<class name>`` and ``n_instances_<class name>``.

    Raises
    ------
    ValidationError
        No labelled rows in the split, or bad settings.
    ModelError
        The model's output does not have the expected layout.
    """
    from tqdm.auto import tqdm

    if int(imgsz) != imgsz or imgsz < 32 or imgsz % _STRIDE:
        raise ValidationError(f"imgsz: expected a positive multiple of {_STRIDE}, got {imgsz!r}")
    if batch < 1:
        raise ValidationError(f"batch: expected a positive integer, got {batch!r}")
    df = _labelled_rows(samples_csv, split, max_images)

    was_training = model.training
    if device is not None:
        model.to(device)
    dev = next(model.parameters()).device
    model.eval()
    try:
        rows = list(df.itertuples(index=False))
        # image sizes from the intrinsics (the contract makes them equal), so images load one batch at a time
        shape0 = np.array([_image_shape(r) for r in rows])
        order = np.argsort(shape0[:, 0] / shape0[:, 1], kind="stable") if rect else np.arange(len(rows))
        shapes = batch_shapes(shape0[order], imgsz, batch) if rect else None
        acc: MetricAccumulator | None = None
        mapping: list[int] | None = None
        starts = range(0, len(order), batch)
        for bi, start in enumerate(tqdm(starts, desc="val", disable=not progress)):
            idx = order[start : start + batch]
            canvas = shapes[bi] if rect else (imgsz, imgsz)
            lb, geo, labels, sizes = [], [], [], []
            for k in idx:
                image = read_color(rows[k].color)
                h0, w0 = image.shape[:2]
                if (h0, w0) != tuple(shape0[k]):
                    raise ValidationError(f"{rows[k].color}: image is {w0}x{h0} but its intrinsics say "
                                          f"{shape0[k][1]}x{shape0[k][0]}")
                labels.append(read_labels(rows[k].labels))
                sizes.append((h0, w0))
                if getattr(model, "in_channels", 3) == 4:  # an RGB + depth model: the depth channel too
                    r = rows[k]
                    image = with_depth(image, read_capture(r.color, r.depth, r.intrinsics).depth_mm())
                im1 = load_val_image(image, imgsz)
                out, ratio, pad = letterbox(im1, canvas, auto=False, scaleup=False, color=pad_values(im1))
                lb.append(out)
                geo.append(((im1.shape[1] * ratio[0] / w0, im1.shape[0] * ratio[1] / h0), pad))
            x = torch.from_numpy(np.stack(lb)).to(dev).permute(0, 3, 1, 2).float() / 255.0
            with torch.no_grad():
                out = model(x)
            if not (isinstance(out, tuple | list) and len(out) == 2 and out[0].ndim == 3 and out[1].ndim == 4):
                raise ModelError("model: eval-mode forward must return (preds [B, 4+nc+32, A], proto [B, 32, h, w])")
            preds, proto = out[0].float(), out[1].float()
            nc = preds.shape[1] - 4 - proto.shape[1]
            if mapping is None:
                mapping = list(range(nc)) if classes is None else [int(c) for c in classes]
                if len(mapping) != nc:
                    raise ModelError(f"classes: the model has {nc} output classes, got a mapping of {len(mapping)}")
                acc = MetricAccumulator(names={c: CLASS_NAMES[c] if c < len(CLASS_NAMES) else str(c) for c in mapping})
            dets = non_max_suppression(preds, conf=conf, iou=iou, multi_label=nc > 1, max_det=max_det, nc=nc)
            cls_map = torch.tensor(mapping, device=dev)
            for j in range(len(idx)):
                d = dets[j]
                p = proto[j]
                if d.shape[0]:
                    logits = (d[:, 6:] @ p.reshape(p.shape[0], -1)).reshape(-1, *p.shape[1:])  # [N, h/4, w/4]
                    pm = crop_to_boxes(logits, d[:, :4] / 4.0) > 0
                else:
                    pm = torch.zeros((0, *p.shape[1:]), dtype=torch.bool, device=dev)
                ratio, pad = geo[j]
                gb, gc, gm = _targets(labels[j], sizes[j], ratio, pad, canvas, set(mapping))
                if gm.shape[1:] != tuple(p.shape[1:]):
                    raise ModelError(f"proto is {tuple(p.shape[1:])} but the 1/4 canvas is {gm.shape[1:]}")
                acc.update(
                    pred_boxes=d[:, :4].cpu().numpy(),
                    pred_conf=d[:, 4].cpu().numpy(),
                    pred_cls=cls_map[d[:, 5].long()].cpu().numpy(),
                    pred_masks=pm.cpu().numpy(),
                    gt_boxes=gb,
                    gt_cls=gc,
                    gt_masks=gm,
                )
    finally:
        model.train(was_training)
    return acc.compute()


def validate_predictor(
    predictor,
    samples_csv: str | os.PathLike[str],
    *,
    split: str | None = None,
    max_images: int | None = None,
    progress: bool = False,
    by: str | None = None,
) -> dict[str, float] | tuple[dict[str, float], dict[str, dict[str, float]]]:
    """Box and mask metrics of a :class:`sunkit.seg.predict.Predictor`'s output at the original resolution.

    The statistics and matching are those of :func:`validate`, but the predictions
    are what the deployed predictor returns, and what the measurement uses: per-detection masks
    resampled to the original image (and, for a two-pass ``zoom`` predictor, from the second pass),
    compared with the ground-truth polygons rasterised at the original resolution. Build the
    predictor with the validation settings (``conf=0.001``, ``iou=0.7``); ``max_det`` bounds the
    memory of the full-resolution masks (30 is plenty for two classes with one instance each).

    Parameters
    ----------
    predictor : sunkit.seg.predict.Predictor
    samples_csv : path
        Manifest (data contract); rows with a blank ``labels`` column are skipped.
    split : str or None
        Rows whose ``split`` equals this; None takes every labelled row.
    max_images : int, optional
        Use only the first ``max_images`` rows (manifest order).
    progress : bool
        Show a progress bar.
    by : str, optional
        A manifest column (e.g. ``"view"``): the metrics are also computed per value of it, in the
        same pass.

    Returns
    -------
    dict of float
        The keys of :func:`validate`.
    (dict of float, dict of str to dict of float)
        With ``by``: the metrics of every row, and those of each value of the column.

    Raises
    ------
    ValidationError
        No labelled rows in the split, or an image whose size disagrees with its intrinsics, or ``by``
        is not a manifest column.
    """
    from tqdm.auto import tqdm

    df = _labelled_rows(samples_csv, split, max_images)
    if by is not None and by not in df.columns:
        raise ValidationError(f"{samples_csv}: no column {by!r} to group the metrics by")
    ids = sorted(set(predictor.config.classes if predictor.config.classes is not None
                     else range(predictor.config.num_classes)))
    names = {c: CLASS_NAMES[c] if c < len(CLASS_NAMES) else str(c) for c in ids}
    acc = MetricAccumulator(names=names)
    groups: dict[str, MetricAccumulator] = {}
    for row in tqdm(list(df.itertuples(index=False)), desc="val (predictor)", disable=not progress):
        image = read_color(row.color)
        h0, w0 = image.shape[:2]
        if (h0, w0) != _image_shape(row):
            raise ValidationError(f"{row.color}: image is {w0}x{h0} but its intrinsics disagree")
        if getattr(predictor, "needs_depth", False):  # an RGB + depth model reads the depth too
            extra = {"depth_mm": read_capture(row.color, row.depth, row.intrinsics).depth_mm()}
        else:
            extra = {}
        res = predictor.predict(image, view=row.view, **extra)
        gb, gc, gm = _targets_full(read_labels(row.labels), (h0, w0), set(ids))
        sinks = [acc]
        if by is not None:
            sinks.append(groups.setdefault(str(getattr(row, by)), MetricAccumulator(names=names)))
        for a in sinks:
            a.update(
                pred_boxes=res.boxes, pred_conf=res.scores, pred_cls=res.classes, pred_masks=res.instance_masks,
                gt_boxes=gb, gt_cls=gc, gt_masks=gm,
            )
    if by is None:
        return acc.compute()
    return acc.compute(), {k: groups[k].compute() for k in sorted(groups)}
