"""Segmentation heads: the YOLO11 Segment head and the LADH head (MBLA-YOLO).

Both heads share one forward:

- training mode: ``(feats, mask_coeffs, proto)`` with ``feats`` a list of three ``[B, 4*reg_max + nc, H_i, W_i]``
  maps (box logits first, then class logits), ``mask_coeffs`` ``[B, nm, A]`` (levels P3, P4, P5 concatenated,
  ``A = sum(H_i * W_i)``) and ``proto`` ``[B, nm, 2 H_0, 2 W_0]``;
- eval mode: ``(preds, proto)`` with ``preds`` ``[B, 4 + nc + nm, A]``: rows 0-3 boxes ``xywh`` in input pixels
  (DFL decoded), then sigmoid class scores, then raw mask coefficients.

Helpers :func:`make_anchors`, :func:`dist2bbox` and :func:`bbox2dist` are shared with the loss.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch
from torch import nn

from sunkit.seg.blocks import DFL, Conv, DWConv, Proto

__all__ = ["make_anchors", "dist2bbox", "bbox2dist", "SegmentHead", "LADHSegmentHead", "DSConv"]


def make_anchors(
    feats: Sequence[torch.Tensor], strides: Sequence[float] | torch.Tensor, offset: float = 0.5
) -> tuple[torch.Tensor, torch.Tensor]:
    """Anchor centres (grid units) and strides of every cell of every level.

    Parameters
    ----------
    feats : sequence of Tensor
        Feature maps ``[B, C, H_i, W_i]`` (only shape, dtype and device are used).
    strides : sequence of float or Tensor
        Stride of each level in input pixels.
    offset : float
        Cell-centre offset (0.5: the centre of cell ``(row, col)`` is ``(col + 0.5, row + 0.5)``).

    Returns
    -------
    anchor_points : Tensor
        ``[A, 2]`` (x, y) in grid units of each level, levels concatenated, row-major within a level.
    stride_tensor : Tensor
        ``[A, 1]`` stride of each anchor.
    """
    points, stride_list = [], []
    dtype, device = feats[0].dtype, feats[0].device
    for i, f in enumerate(feats):
        h, w = f.shape[-2:]
        sx = torch.arange(w, device=device, dtype=dtype) + offset
        sy = torch.arange(h, device=device, dtype=dtype) + offset
        gy, gx = torch.meshgrid(sy, sx, indexing="ij")
        points.append(torch.stack((gx, gy), -1).view(-1, 2))
        s = float(strides[i])
        stride_list.append(torch.full((h * w, 1), s, dtype=dtype, device=device))
    return torch.cat(points), torch.cat(stride_list)


def dist2bbox(
    distance: torch.Tensor, anchor_points: torch.Tensor, xywh: bool = True, dim: int = -1
) -> torch.Tensor:
    """Convert (left, top, right, bottom) distances from anchor points to boxes.

    Parameters
    ----------
    distance : Tensor
        ``[..., 4, ...]`` ltrb distances along ``dim``.
    anchor_points : Tensor
        (x, y) anchors broadcastable to ``distance`` with 2 entries along ``dim``.
    xywh : bool
        Return centre-size boxes when True, corner boxes ``xyxy`` otherwise.
    dim : int
        Axis holding the 4 coordinates.

    Returns
    -------
    Tensor
        Boxes in the units of the inputs, same shape as ``distance``.
    """
    lt, rb = distance.chunk(2, dim)
    x1y1 = anchor_points - lt
    x2y2 = anchor_points + rb
    if xywh:
        return torch.cat(((x1y1 + x2y2) / 2, x2y2 - x1y1), dim)
    return torch.cat((x1y1, x2y2), dim)


def bbox2dist(anchor_points: torch.Tensor, bbox: torch.Tensor, reg_max: int) -> torch.Tensor:
    """Inverse of :func:`dist2bbox` for ``xyxy`` boxes: ltrb distances clamped to ``[0, reg_max - 1 - 0.01]``.

    Shapes: ``anchor_points [..., 2]``, ``bbox [..., 4]`` -> ``[..., 4]`` (grid units).
    """
    x1y1, x2y2 = bbox.chunk(2, -1)
    return torch.cat((anchor_points - x1y1, x2y2 - anchor_points), -1).clamp_(0, reg_max - 1 - 0.01)


class DSConv(nn.Sequential):
    """Depthwise-separable conv: depthwise 3x3 ``c1->c1`` (BN, SiLU) then 1x1 ``c1->c2`` (BN, SiLU)."""

    def __init__(self, c1: int, c2: int, k: int = 3) -> None:
        super().__init__(DWConv(c1, c1, k), Conv(c1, c2, 1))


class SegmentHead(nn.Module):
    """YOLO11 Segment head (non-legacy class branch), anchor-free with DFL box regression.

    Parameters
    ----------
    nc : int
        Number of classes.
    nm : int
        Number of mask coefficients / prototypes.
    npr : int
        Prototype hidden width.
    ch : sequence of int
        Input channels of P3, P4, P5.
    strides : sequence of float
        Strides of P3, P4, P5 in input pixels.
    reg_max : int
        DFL bins per box side.
    proto_fine : int
        Channels of the stride-4 features the prototypes also read (0: none, the reference head;
        see :class:`sunkit.seg.blocks.Proto`).
    """

    def __init__(
        self,
        nc: int = 2,
        *,
        nm: int = 32,
        npr: int = 64,
        ch: Sequence[int] = (64, 128, 256),
        strides: Sequence[float] = (8.0, 16.0, 32.0),
        reg_max: int = 16,
        proto_fine: int = 0,
    ) -> None:
        super().__init__()
        if nc < 1:
            raise ValueError(f"nc must be >= 1, got {nc}")
        self.nc = nc
        self.nm = nm
        self.nl = len(ch)
        self.reg_max = reg_max
        self.no = nc + 4 * reg_max
        self.strides_px = tuple(float(s) for s in strides)  # python floats: export-friendly
        self.register_buffer("stride", torch.tensor(self.strides_px), persistent=False)
        c2 = max(16, ch[0] // 4, 4 * reg_max)
        c3 = max(ch[0], min(nc, 100))
        c4 = max(ch[0] // 4, nm)
        self.cv2 = nn.ModuleList(self._box_branch(x, c2) for x in ch)
        self.cv3 = nn.ModuleList(self._cls_branch(x, c3) for x in ch)
        self.cv4 = nn.ModuleList(self._mask_branch(x, c4) for x in ch)
        self.proto = Proto(ch[0], npr, nm, fine=proto_fine)
        self.dfl = DFL(reg_max)
        self.bias_init()

    # --- branch builders (overridden by LADH) -------------------------------------------------
    def _box_branch(self, x: int, c2: int) -> nn.Sequential:
        return nn.Sequential(Conv(x, c2, 3), Conv(c2, c2, 3), nn.Conv2d(c2, 4 * self.reg_max, 1))

    def _cls_branch(self, x: int, c3: int) -> nn.Sequential:
        return nn.Sequential(
            nn.Sequential(DWConv(x, x, 3), Conv(x, c3, 1)),
            nn.Sequential(DWConv(c3, c3, 3), Conv(c3, c3, 1)),
            nn.Conv2d(c3, self.nc, 1),
        )

    def _mask_branch(self, x: int, c4: int) -> nn.Sequential:
        return nn.Sequential(Conv(x, c4, 3), Conv(c4, c4, 3), nn.Conv2d(c4, self.nm, 1))

    @torch.no_grad()
    def bias_init(self) -> None:
        """Box bias 1.0; class bias ``log(5 / nc / (640 / s)^2)`` per level (reference 8.3 values)."""
        for a, b, s in zip(self.cv2, self.cv3, self.strides_px, strict=True):
            a[-1].bias.fill_(1.0)
            b[-1].bias.fill_(math.log(5 / self.nc / (640 / s) ** 2))

    # --- forward ----------------------------------------------------------------------------
    def forward(
        self, x: Sequence[torch.Tensor], *, raw: bool | None = None
    ) -> tuple[list[torch.Tensor], torch.Tensor, torch.Tensor] | tuple[torch.Tensor, torch.Tensor]:
        """Run the head on ``[P3, P4, P5]``.

        Parameters
        ----------
        x : sequence of Tensor
            ``[B, ch[i], H_i, W_i]`` for the three levels, then (with ``proto_fine``) the stride-4
            features ``[B, proto_fine, 2 H_0, 2 W_0]`` the prototypes also read.
        raw : bool, optional
            Return the training outputs (True) or the decoded outputs (False); default follows
            ``self.training``.

        Returns
        -------
        tuple
            Training: ``(feats, mask_coeffs [B, nm, A], proto [B, nm, 2H_0, 2W_0])``.
            Eval: ``(preds [B, 4 + nc + nm, A], proto)``.
        """
        if raw is None:
            raw = self.training
        b = x[0].shape[0]
        proto = self.proto(x[0], x[self.nl] if len(x) > self.nl else None)  # [B, nm, 2H0, 2W0]
        mc = torch.cat([self.cv4[i](x[i]).view(b, self.nm, -1) for i in range(self.nl)], 2)  # [B, nm, A]
        feats = [torch.cat((self.cv2[i](x[i]), self.cv3[i](x[i])), 1) for i in range(self.nl)]
        if raw:
            return feats, mc, proto
        return torch.cat((self.decode(feats), mc), 1), proto

    def decode(self, feats: Sequence[torch.Tensor]) -> torch.Tensor:
        """Decode raw level maps to ``[B, 4 + nc, A]``: xywh pixels then sigmoid scores."""
        b = feats[0].shape[0]
        x_cat = torch.cat([f.view(b, self.no, -1) for f in feats], 2)  # [B, no, A]
        box, cls = x_cat.split((4 * self.reg_max, self.nc), 1)
        anchors, strides = make_anchors(feats, self.strides_px, 0.5)  # [A, 2], [A, 1]
        dbox = dist2bbox(self.dfl(box), anchors.t().unsqueeze(0), xywh=True, dim=1) * strides.t()
        return torch.cat((dbox, cls.sigmoid()), 1)


class LADHSegmentHead(SegmentHead):
    """Lightweight Asymmetric Detection Head, segmentation version (a port of the MBLA-YOLO paper's description).

    Box: DSConv x->c2, DSConv c2->c2, DSConv c2->c2, Conv1x1 c2->c2, Conv2d 1x1 c2->4*reg_max.
    Class: Conv1x1 x->c3, Conv1x1 c3->c3, Conv2d 1x1 c3->nc.
    Mask coefficients: DSConv x->c4, DSConv c4->c4, Conv1x1 c4->c4, Conv2d 1x1 c4->nm.
    Proto, DFL, widths, bias init and outputs are those of :class:`SegmentHead`.
    """

    def _box_branch(self, x: int, c2: int) -> nn.Sequential:
        return nn.Sequential(
            DSConv(x, c2), DSConv(c2, c2), DSConv(c2, c2), Conv(c2, c2, 1), nn.Conv2d(c2, 4 * self.reg_max, 1)
        )

    def _cls_branch(self, x: int, c3: int) -> nn.Sequential:
        return nn.Sequential(Conv(x, c3, 1), Conv(c3, c3, 1), nn.Conv2d(c3, self.nc, 1))

    def _mask_branch(self, x: int, c4: int) -> nn.Sequential:
        return nn.Sequential(DSConv(x, c4), DSConv(c4, c4), Conv(c4, c4, 1), nn.Conv2d(c4, self.nm, 1))
