"""Torch-only non-maximum suppression for YOLO-seg outputs (the reference inference post-processing, no torchvision).

The raw eval-mode output of the model is ``(B, 4 + nc + nm, A)``: per anchor a box ``cx, cy, w, h`` in
letterboxed input pixels, ``nc`` sigmoid class scores and ``nm`` (32) mask coefficients.
:func:`non_max_suppression` turns it into one ``(n, 6 + nm)`` tensor per image with rows
``[x1, y1, x2, y2, conf, cls, coeff_0 ... coeff_{nm-1}]`` sorted by confidence, descending.
"""

from __future__ import annotations

import torch

from sunkit.errors import ValidationError
from sunkit.seg.boxes import xywh2xyxy

__all__ = ["xywh2xyxy", "box_iou", "nms", "non_max_suppression"]

#: Class offset for class-aware NMS: boxes of class c are shifted by c * MAX_WH pixels.
MAX_WH = 7680


def box_iou(box1: torch.Tensor, box2: torch.Tensor, *, eps: float = 0.0) -> torch.Tensor:
    """IoU matrix of two sets of xyxy boxes.

    Parameters
    ----------
    box1 : (N, 4) float tensor
    box2 : (M, 4) float tensor
    eps : float
        Added to the union (0 for NMS, like torchvision; 1e-7 for the metrics).

    Returns
    -------
    (N, M) float tensor
    """
    area1 = (box1[:, 2] - box1[:, 0]).clamp(min=0) * (box1[:, 3] - box1[:, 1]).clamp(min=0)
    area2 = (box2[:, 2] - box2[:, 0]).clamp(min=0) * (box2[:, 3] - box2[:, 1]).clamp(min=0)
    lt = torch.maximum(box1[:, None, :2], box2[None, :, :2])  # [N, M, 2]
    rb = torch.minimum(box1[:, None, 2:4], box2[None, :, 2:4])  # [N, M, 2]
    wh = (rb - lt).clamp(min=0)
    inter = wh[..., 0] * wh[..., 1]
    return inter / (area1[:, None] + area2[None, :] - inter + eps)


def nms(boxes: torch.Tensor, scores: torch.Tensor, iou_threshold: float, *, max_keep: int | None = None) -> torch.Tensor:
    """Greedy NMS with the semantics of ``torchvision.ops.nms``.

    Boxes are visited in descending score order (stable for ties); a box is discarded when its IoU
    with an already kept box is strictly greater than ``iou_threshold``.

    Parameters
    ----------
    boxes : (N, 4) float tensor, xyxy
    scores : (N,) float tensor
    iou_threshold : float
    max_keep : int, optional
        Stop once this many boxes are kept. The greedy pass is sequential, so this returns exactly the
        first ``max_keep`` indices of the full result.

    Returns
    -------
    (K,) int64 tensor of kept indices, sorted by descending score.
    """
    if boxes.ndim != 2 or boxes.shape[-1] != 4 or scores.shape != boxes.shape[:1]:
        raise ValidationError(f"nms: expected boxes (N, 4) and scores (N,), got {tuple(boxes.shape)} and {tuple(scores.shape)}")
    n = boxes.shape[0]
    if n == 0:
        return torch.zeros(0, dtype=torch.long, device=boxes.device)
    order = torch.sort(scores, descending=True, stable=True).indices
    b = boxes[order].float()
    area = (b[:, 2] - b[:, 0]).clamp(min=0) * (b[:, 3] - b[:, 1]).clamp(min=0)
    alive = torch.ones(n, dtype=torch.bool, device=b.device)
    keep: list[int] = []
    limit = n if max_keep is None else min(n, int(max_keep))
    i = 0
    while i < n and len(keep) < limit:
        keep.append(i)
        rest = torch.arange(i + 1, n, device=b.device)
        rest = rest[alive[i + 1 :]]
        if rest.numel() == 0:
            break
        lt = torch.maximum(b[i, :2], b[rest, :2])
        rb = torch.minimum(b[i, 2:], b[rest, 2:])
        wh = (rb - lt).clamp(min=0)
        inter = wh[:, 0] * wh[:, 1]
        iou = inter / (area[i] + area[rest] - inter)
        alive[rest[iou > iou_threshold]] = False
        nxt = torch.nonzero(alive[i + 1 :])
        if nxt.numel() == 0:
            break
        i = i + 1 + int(nxt[0, 0])
    return order[torch.tensor(keep, dtype=torch.long, device=b.device)]


def non_max_suppression(
    prediction: torch.Tensor,
    *,
    conf: float = 0.25,
    iou: float = 0.7,
    multi_label: bool = False,
    agnostic: bool = False,
    max_det: int = 300,
    max_nms: int = 30000,
    nc: int | None = None,
    classes: list[int] | None = None,
) -> list[torch.Tensor]:
    """Filter raw YOLO-seg predictions by confidence and class-aware NMS (reference post-processing).

    Parameters
    ----------
    prediction : (B, 4 + nc + nm, A) float tensor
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
    list of B tensors (n, 6 + nm)
        Rows ``[x1, y1, x2, y2, conf, cls, coeffs...]`` sorted by descending confidence.
    """
    if prediction.ndim != 3:
        raise ValidationError(f"prediction: expected (B, 4+nc+nm, A), got shape {tuple(prediction.shape)}")
    if not 0.0 <= conf <= 1.0 or not 0.0 <= iou <= 1.0:
        raise ValidationError(f"conf and iou: expected values in [0, 1], got conf={conf}, iou={iou}")
    bs, ch, _ = prediction.shape
    nc = ch - 4 - 32 if nc is None else int(nc)
    if nc < 1 or nc > ch - 4:
        raise ValidationError(f"nc: expected 1..{ch - 4} for {ch} channels, got {nc}")
    nm = ch - 4 - nc
    mi = 4 + nc
    candidates = prediction[:, 4:mi].amax(1) > conf  # [B, A]
    pred = prediction.transpose(-1, -2)  # [B, A, 4+nc+nm]
    out: list[torch.Tensor] = []
    for xi in range(bs):
        x = pred[xi][candidates[xi]]  # [n, 4+nc+nm]
        if x.shape[0] == 0:
            out.append(torch.zeros((0, 6 + nm), dtype=prediction.dtype, device=prediction.device))
            continue
        box = xywh2xyxy(x[:, :4])
        cls_scores = x[:, 4:mi]
        coeffs = x[:, mi:]
        if multi_label and nc > 1:
            i, j = torch.nonzero(cls_scores > conf, as_tuple=True)
            x = torch.cat([box[i], cls_scores[i, j, None], j[:, None].to(x.dtype), coeffs[i]], 1)
        else:
            best, j = cls_scores.max(1, keepdim=True)
            x = torch.cat([box, best, j.to(x.dtype), coeffs], 1)[best.view(-1) > conf]
        if classes is not None:
            x = x[(x[:, 5:6] == torch.tensor(classes, device=x.device, dtype=x.dtype)).any(1)]
        if x.shape[0] == 0:
            out.append(torch.zeros((0, 6 + nm), dtype=prediction.dtype, device=prediction.device))
            continue
        order = torch.sort(x[:, 4], descending=True, stable=True).indices[:max_nms]
        x = x[order]
        offset = x[:, 5:6] * (0 if agnostic else MAX_WH)
        keep = nms(x[:, :4] + offset, x[:, 4], iou, max_keep=max_det)
        out.append(x[keep[:max_det]])
    return out
