"""Box geometry for the segmentation loss and post-processing: format conversion, IoU / CIoU.

Boxes are ``xyxy`` (x1, y1, x2, y2) unless a name says ``xywh`` (centre x, centre y, width, height).
Every function works on the last axis and broadcasts over the leading ones; the unit (pixels,
grid cells or normalised) is whatever the caller passes in, because IoU and CIoU are scale-free.
The anchor helpers (``make_anchors``, ``dist2bbox``, ``bbox2dist``) live with the head in
:mod:`sunkit.seg.head`.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # the conversions work on arrays without torch; the IoUs are the loss's (torch)
    import torch

__all__ = ["xywh2xyxy", "xyxy2xywh", "bbox_iou", "box_area"]


def xywh2xyxy(x: torch.Tensor | np.ndarray) -> torch.Tensor | np.ndarray:
    """Convert boxes from centre-size to corners.

    Parameters
    ----------
    x : (..., 4) tensor or array
        ``cx, cy, w, h``.

    Returns
    -------
    (..., 4) same type and dtype as ``x``: ``x1, y1, x2, y2``.
    """
    y = x.clone() if hasattr(x, "clone") else np.array(x, copy=True)
    half_w, half_h = x[..., 2] / 2, x[..., 3] / 2
    y[..., 0] = x[..., 0] - half_w
    y[..., 1] = x[..., 1] - half_h
    y[..., 2] = x[..., 0] + half_w
    y[..., 3] = x[..., 1] + half_h
    return y


def xyxy2xywh(x: torch.Tensor | np.ndarray) -> torch.Tensor | np.ndarray:
    """Convert boxes from corners to centre-size.

    Parameters
    ----------
    x : (..., 4) tensor or array
        ``x1, y1, x2, y2``.

    Returns
    -------
    (..., 4) same type and dtype as ``x``: ``cx, cy, w, h``.
    """
    y = x.clone() if hasattr(x, "clone") else np.array(x, copy=True)
    y[..., 0] = (x[..., 0] + x[..., 2]) / 2
    y[..., 1] = (x[..., 1] + x[..., 3]) / 2
    y[..., 2] = x[..., 2] - x[..., 0]
    y[..., 3] = x[..., 3] - x[..., 1]
    return y


def box_area(boxes: torch.Tensor) -> torch.Tensor:
    """Area of ``(..., 4)`` xyxy boxes, ``(...)``; degenerate boxes give 0."""
    return (boxes[..., 2] - boxes[..., 0]).clamp(min=0) * (boxes[..., 3] - boxes[..., 1]).clamp(min=0)


def bbox_iou(
    box1: torch.Tensor,
    box2: torch.Tensor,
    *,
    xywh: bool = False,
    ciou: bool = False,
    eps: float = 1e-7,
) -> torch.Tensor:
    """Element-wise IoU or Complete-IoU of two broadcastable sets of boxes.

    CIoU (Zheng et al., AAAI 2020) is ``IoU - rho^2 / c^2 - alpha * v`` with ``rho`` the distance
    between the box centres, ``c`` the diagonal of the smallest enclosing box,
    ``v = 4 / pi^2 * (atan(w2 / h2) - atan(w1 / h1))^2`` and ``alpha = v / (v - IoU + 1 + eps)``
    computed without gradient (as in the YOLO11 loss).  Heights get ``+ eps`` so zero-height boxes stay finite.

    Parameters
    ----------
    box1, box2 : (..., 4) float tensors
        Boxes in the same unit, broadcastable against each other.
    xywh : bool
        Boxes are centre-size instead of corners.
    ciou : bool
        Return CIoU instead of plain IoU.
    eps : float
        Stabiliser of the divisions.

    Returns
    -------
    (...) tensor
        IoU in [0, 1], or CIoU in [-1.5, 1].
    """
    import torch

    if xywh:
        box1, box2 = xywh2xyxy(box1), xywh2xyxy(box2)
    b1_x1, b1_y1, b1_x2, b1_y2 = box1.unbind(-1)
    b2_x1, b2_y1, b2_x2, b2_y2 = box2.unbind(-1)
    w1, h1 = b1_x2 - b1_x1, b1_y2 - b1_y1 + eps
    w2, h2 = b2_x2 - b2_x1, b2_y2 - b2_y1 + eps

    inter = (torch.minimum(b1_x2, b2_x2) - torch.maximum(b1_x1, b2_x1)).clamp(min=0) * (
        torch.minimum(b1_y2, b2_y2) - torch.maximum(b1_y1, b2_y1)
    ).clamp(min=0)
    union = w1 * h1 + w2 * h2 - inter + eps
    iou = inter / union
    if not ciou:
        return iou

    cw = torch.maximum(b1_x2, b2_x2) - torch.minimum(b1_x1, b2_x1)  # enclosing box width
    ch = torch.maximum(b1_y2, b2_y2) - torch.minimum(b1_y1, b2_y1)  # and height
    c2 = cw.pow(2) + ch.pow(2) + eps  # squared diagonal
    rho2 = ((b2_x1 + b2_x2 - b1_x1 - b1_x2).pow(2) + (b2_y1 + b2_y2 - b1_y1 - b1_y2).pow(2)) / 4
    v = (4 / math.pi**2) * (torch.atan(w2 / h2) - torch.atan(w1 / h1)).pow(2)
    with torch.no_grad():
        alpha = v / (v - iou + (1 + eps))
    return iou - (rho2 / c2 + v * alpha)
