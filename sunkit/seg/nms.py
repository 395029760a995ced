"""Non-maximum suppression for YOLO-seg outputs (the inference post-processing, no torchvision).

The raw eval-mode output of the model is ``(B, 4 + nc + nm, A)``: per anchor a box ``cx, cy, w, h`` in
letterboxed input pixels, ``nc`` sigmoid class scores and ``nm`` (32) mask coefficients.
:func:`non_max_suppression` turns it into one ``(n, 6 + nm)`` array per image with rows
``[x1, y1, x2, y2, conf, cls, coeff_0 ... coeff_{nm-1}]`` sorted by confidence, descending.

The arithmetic is numpy (float32 in, float32 out), so the predictor's ONNX Runtime path never
imports torch; torch tensors are accepted too and come back as tensors (training's validation).
"""

from __future__ import annotations

import numpy as np

from sunkit.errors import ValidationError
from sunkit.seg.boxes import xywh2xyxy

__all__ = ["xywh2xyxy", "box_iou", "nms", "non_max_suppression"]

#: Class offset for class-aware NMS: boxes of class c are shifted by c * MAX_WH pixels.
MAX_WH = 7680


def _is_tensor(x) -> bool:
    return type(x).__module__.startswith("torch")


def _to_tensor(x: np.ndarray, like):
    import torch  # only when a tensor came in

    return torch.from_numpy(np.ascontiguousarray(x)).to(like.device)


def box_iou(box1, box2, *, eps: float = 0.0):
    """IoU matrix of two sets of xyxy boxes.

    Parameters
    ----------
    box1 : (N, 4) float array or tensor
    box2 : (M, 4) float array or tensor
    eps : float
        Added to the union (0 for NMS, like torchvision; 1e-7 for the metrics).

    Returns
    -------
    (N, M) float, the type of ``box1``.
    """
    tensor = _is_tensor(box1)
    a, b = (np.asarray(v.detach().cpu() if _is_tensor(v) else v) for v in (box1, box2))
    area1 = (a[:, 2] - a[:, 0]).clip(min=0) * (a[:, 3] - a[:, 1]).clip(min=0)
    area2 = (b[:, 2] - b[:, 0]).clip(min=0) * (b[:, 3] - b[:, 1]).clip(min=0)
    lt = np.maximum(a[:, None, :2], b[None, :, :2])  # [N, M, 2]
    rb = np.minimum(a[:, None, 2:4], b[None, :, 2:4])  # [N, M, 2]
    wh = (rb - lt).clip(min=0)
    inter = wh[..., 0] * wh[..., 1]
    out = inter / (area1[:, None] + area2[None, :] - inter + np.asarray(eps, a.dtype))
    return _to_tensor(out, box1) if tensor else out


def nms(boxes, scores, iou_threshold: float, *, max_keep: int | None = None):
    """Greedy NMS with the semantics of ``torchvision.ops.nms``.

    Boxes are visited in descending score order (stable for ties); a box is discarded when its IoU
    with an already kept box is strictly greater than ``iou_threshold``.

    Parameters
    ----------
    boxes : (N, 4) float array or tensor, xyxy
    scores : (N,) float array or tensor
    iou_threshold : float
    max_keep : int, optional
        Stop once this many boxes are kept. The greedy pass is sequential, so this returns exactly the
        first ``max_keep`` indices of the full result.

    Returns
    -------
    (K,) int64 indices of the kept boxes (the type of ``boxes``), sorted by descending score.
    """
    if boxes.ndim != 2 or boxes.shape[-1] != 4 or tuple(scores.shape) != tuple(boxes.shape[:1]):
        raise ValidationError(f"nms: expected boxes (N, 4) and scores (N,), got {tuple(boxes.shape)} and {tuple(scores.shape)}")
    tensor = _is_tensor(boxes)
    bx = np.asarray(boxes.detach().cpu() if tensor else boxes)
    sc = np.asarray(scores.detach().cpu() if _is_tensor(scores) else scores)
    keep = _nms(bx, sc, float(iou_threshold), max_keep)
    return _to_tensor(keep, boxes) if tensor else keep


def _nms(boxes: np.ndarray, scores: np.ndarray, iou_threshold: float, max_keep: int | None) -> np.ndarray:
    n = boxes.shape[0]
    if n == 0:
        return np.zeros(0, dtype=np.int64)
    order = np.argsort(-scores, kind="stable")
    b = boxes[order].astype(np.float32, copy=False)
    area = (b[:, 2] - b[:, 0]).clip(min=0) * (b[:, 3] - b[:, 1]).clip(min=0)
    alive = np.ones(n, dtype=bool)
    keep: list[int] = []
    limit = n if max_keep is None else min(n, int(max_keep))
    thr = np.float32(iou_threshold)
    i = 0
    while i < n and len(keep) < limit:
        keep.append(i)
        rest = np.flatnonzero(alive[i + 1 :]) + (i + 1)
        if rest.size == 0:
            break
        lt = np.maximum(b[i, :2], b[rest, :2])
        rb = np.minimum(b[i, 2:], b[rest, 2:])
        wh = (rb - lt).clip(min=0)
        inter = wh[:, 0] * wh[:, 1]
        iou = inter / (area[i] + area[rest] - inter)
        alive[rest[iou > thr]] = False
        nxt = np.flatnonzero(alive[i + 1 :])
        if nxt.size == 0:
            break
        i = i + 1 + int(nxt[0])
    return order[np.asarray(keep, dtype=np.int64)]


def non_max_suppression(
    prediction,
    *,
    conf: float = 0.25,
    iou: float = 0.7,
    multi_label: bool = False,
    agnostic: bool = False,
    max_det: int = 300,
    max_nms: int = 30000,
    nc: int | None = None,
    classes: list[int] | None = None,
) -> list:
    """Filter raw YOLO-seg predictions by confidence and class-aware NMS.

    Parameters
    ----------
    prediction : (B, 4 + nc + nm, A) float array or tensor
        Eval-mode model output: ``cx, cy, w, h`` (letterboxed input pixels), ``nc`` sigmoid scores,
        ``nm`` mask coefficients.
    conf : float
        Keep candidates whose score exceeds this (0.25 predict, 0.001 val).
    iou : float
        NMS IoU threshold (0.7).
    multi_label : bool
        One detection per (box, class) pair above ``conf`` (val with nc > 1); else the best class only.
    agnostic : bool
        Class-agnostic NMS (no class offset).
    max_det : int
        Detections kept per image after NMS.
    max_nms : int
        Candidates kept (by confidence) before NMS.
    nc : int, optional
        Number of classes; default ``C - 4 - 32``.
    classes : list of int, optional
        Keep only these model class indices.

    Returns
    -------
    list of B (n, 6 + nm) arrays (tensors when ``prediction`` is a tensor)
        Rows ``[x1, y1, x2, y2, conf, cls, coeffs...]`` sorted by descending confidence.
    """
    if prediction.ndim != 3:
        raise ValidationError(f"prediction: expected (B, 4+nc+nm, A), got shape {tuple(prediction.shape)}")
    if not 0.0 <= conf <= 1.0 or not 0.0 <= iou <= 1.0:
        raise ValidationError(f"conf and iou: expected values in [0, 1], got conf={conf}, iou={iou}")
    tensor = _is_tensor(prediction)
    arr = np.asarray(prediction.detach().cpu() if tensor else prediction)
    bs, ch, _ = arr.shape
    nc = ch - 4 - 32 if nc is None else int(nc)
    if nc < 1 or nc > ch - 4:
        raise ValidationError(f"nc: expected 1..{ch - 4} for {ch} channels, got {nc}")
    nm = ch - 4 - nc
    mi = 4 + nc
    candidates = arr[:, 4:mi].max(1) > conf  # [B, A]
    out: list[np.ndarray] = []
    for xi in range(bs):
        x = arr[xi][:, candidates[xi]].T  # [n, 4+nc+nm]
        if x.shape[0] == 0:
            out.append(np.zeros((0, 6 + nm), dtype=arr.dtype))
            continue
        box = xywh2xyxy(x[:, :4])
        cls_scores = x[:, 4:mi]
        coeffs = x[:, mi:]
        if multi_label and nc > 1:
            i, j = np.nonzero(cls_scores > conf)
            x = np.concatenate([box[i], cls_scores[i, j, None], j[:, None].astype(x.dtype), coeffs[i]], 1)
        else:
            j = cls_scores.argmax(1)
            best = cls_scores[np.arange(len(j)), j][:, None]
            x = np.concatenate([box, best, j[:, None].astype(x.dtype), coeffs], 1)[best[:, 0] > conf]
        if classes is not None:
            x = x[np.isin(x[:, 5], np.asarray(classes, dtype=x.dtype))]
        if x.shape[0] == 0:
            out.append(np.zeros((0, 6 + nm), dtype=arr.dtype))
            continue
        x = x[np.argsort(-x[:, 4], kind="stable")[:max_nms]]
        offset = x[:, 5:6] * (0 if agnostic else MAX_WH)
        keep = _nms(x[:, :4] + offset, x[:, 4], iou, max_det)
        out.append(np.ascontiguousarray(x[keep[:max_det]]))
    return [_to_tensor(o, prediction) for o in out] if tensor else out
