"""Task-aligned label assignment (TOOD, Feng et al. 2021) as the YOLO11 loss uses it.

Each ground-truth box picks the ``topk`` anchors whose centres lie inside it and whose alignment
``score^alpha * CIoU^beta`` is highest; an anchor claimed by several boxes keeps the one it overlaps
most.  The soft classification target of a positive is its alignment, rescaled per box so that the
largest alignment of that box equals its largest CIoU.
"""

from __future__ import annotations

import torch
from torch import nn

from sunkit.seg.boxes import bbox_iou

__all__ = ["TaskAlignedAssigner", "anchors_inside_boxes"]


def anchors_inside_boxes(
    anchor_points: torch.Tensor, gt_bboxes: torch.Tensor, eps: float = 1e-9
) -> torch.Tensor:
    """Which anchor centres lie strictly inside which boxes.

    Parameters
    ----------
    anchor_points : (A, 2) float
        Anchor centres ``x, y`` (pixels).
    gt_bboxes : (B, M, 4) float
        xyxy boxes in the same unit.
    eps : float
        An anchor is inside when all four distances to the sides exceed ``eps``.

    Returns
    -------
    (B, M, A) bool
    """
    b, m, _ = gt_bboxes.shape
    lt, rb = gt_bboxes.view(-1, 1, 4).chunk(2, 2)  # [B*M, 1, 2] each
    deltas = torch.cat((anchor_points[None] - lt, rb - anchor_points[None]), dim=2)  # [B*M, A, 4]
    return deltas.amin(2).gt(eps).view(b, m, -1)


class TaskAlignedAssigner(nn.Module):
    """Assign ground-truth boxes to anchors by task alignment.

    Parameters
    ----------
    num_classes : int
        Number of classes of the classification target.
    topk : int
        Candidates kept per ground-truth box.
    alpha, beta : float
        Exponents of the classification score and of the CIoU in the alignment metric.
    eps : float
        Stabiliser of the normalisation.
    """

    def __init__(
        self, num_classes: int, *, topk: int = 10, alpha: float = 0.5, beta: float = 6.0, eps: float = 1e-9
    ):
        super().__init__()
        self.num_classes = int(num_classes)
        self.topk = int(topk)
        self.alpha = float(alpha)
        self.beta = float(beta)
        self.eps = float(eps)

    @torch.no_grad()
    def forward(
        self,
        pd_scores: torch.Tensor,
        pd_bboxes: torch.Tensor,
        anc_points: torch.Tensor,
        gt_labels: torch.Tensor,
        gt_bboxes: torch.Tensor,
        mask_gt: torch.Tensor,
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        """Compute the targets of one batch.

        Parameters
        ----------
        pd_scores : (B, A, C) float
            Predicted class probabilities (after sigmoid, detached).
        pd_bboxes : (B, A, 4) float
            Predicted xyxy boxes in pixels.
        anc_points : (A, 2) float
            Anchor centres in pixels.
        gt_labels : (B, M, 1) long or float
            Class of each (padded) ground-truth box.
        gt_bboxes : (B, M, 4) float
            xyxy ground-truth boxes in pixels (padding rows are zeros).
        mask_gt : (B, M, 1) bool or float
            Real (non-padding) rows.

        Returns
        -------
        target_labels : (B, A) long
            Class of the box assigned to each anchor (0 for background anchors).
        target_bboxes : (B, A, 4) float
            Assigned box in pixels.
        target_scores : (B, A, C) float
            Soft one-hot classification targets (all zero for background).
        fg_mask : (B, A) bool
            Positive anchors.
        target_gt_idx : (B, A) long
            Index of the assigned box within its image (0 for background anchors).
        """
        bs, n_anchors, _ = pd_scores.shape
        n_max = gt_bboxes.shape[1]
        device = pd_scores.device
        if n_max == 0:
            return (
                torch.zeros(bs, n_anchors, dtype=torch.long, device=device),
                torch.zeros(bs, n_anchors, 4, dtype=pd_bboxes.dtype, device=device),
                torch.zeros_like(pd_scores),
                torch.zeros(bs, n_anchors, dtype=torch.bool, device=device),
                torch.zeros(bs, n_anchors, dtype=torch.long, device=device),
            )
        gt_labels = gt_labels.long()
        mask_gt = mask_gt.bool()

        # 1. candidates: anchor centre inside a real box
        in_gts = anchors_inside_boxes(anc_points, gt_bboxes) & mask_gt  # [B, M, A]

        # 2-3. overlaps and alignment on candidates only
        overlaps = torch.zeros(bs, n_max, n_anchors, dtype=pd_bboxes.dtype, device=device)
        bbox_scores = torch.zeros(bs, n_max, n_anchors, dtype=pd_scores.dtype, device=device)
        b_idx, m_idx, a_idx = in_gts.nonzero(as_tuple=True)
        if b_idx.numel():
            cls_idx = gt_labels[b_idx, m_idx, 0]
            bbox_scores[b_idx, m_idx, a_idx] = pd_scores[b_idx, a_idx, cls_idx]
            ious = bbox_iou(gt_bboxes[b_idx, m_idx], pd_bboxes[b_idx, a_idx], ciou=True)
            overlaps[b_idx, m_idx, a_idx] = ious.clamp_(min=0).to(overlaps.dtype)
        align_metric = bbox_scores.pow(self.alpha) * overlaps.pow(self.beta)  # [B, M, A]

        # 4. top-k anchors per box
        k = min(self.topk, n_anchors)
        topk_idx = torch.topk(align_metric, k, dim=-1, largest=True).indices  # [B, M, k]
        in_topk = torch.zeros_like(in_gts).scatter_(-1, topk_idx, True)
        mask_pos = in_topk & in_gts  # [B, M, A]

        # 5. an anchor claimed by several boxes keeps the one with the largest CIoU
        fg_count = mask_pos.sum(1)  # [B, A]
        if fg_count.max() > 1:
            multi = (fg_count > 1).unsqueeze(1).expand(-1, n_max, -1)
            best = overlaps.argmax(1)  # [B, A]
            best_onehot = torch.zeros_like(mask_pos).scatter_(1, best.unsqueeze(1), True)
            mask_pos = torch.where(multi, best_onehot, mask_pos)
        fg_mask = mask_pos.any(1)  # [B, A]
        target_gt_idx = mask_pos.to(torch.uint8).argmax(1)  # [B, A]

        # gather the targets
        batch_ind = torch.arange(bs, device=device).unsqueeze(1)  # [B, 1]
        target_labels = gt_labels[..., 0][batch_ind, target_gt_idx]  # [B, A]
        target_labels = target_labels.clamp_(0, max(self.num_classes - 1, 0))
        target_bboxes = gt_bboxes[batch_ind, target_gt_idx]  # [B, A, 4]
        target_scores = torch.zeros(bs, n_anchors, self.num_classes, dtype=pd_scores.dtype, device=device)
        target_scores.scatter_(2, target_labels.unsqueeze(-1), 1.0)
        target_scores = target_scores * fg_mask.unsqueeze(-1)

        # 6. soft targets: alignment rescaled per box so its maximum equals the box's best CIoU
        align_metric = align_metric * mask_pos
        pos_align = align_metric.amax(-1, keepdim=True)  # [B, M, 1]
        pos_overlap = (overlaps * mask_pos).amax(-1, keepdim=True)  # [B, M, 1]
        norm_align = (align_metric * pos_overlap / (pos_align + self.eps)).amax(1)  # [B, A]
        target_scores = target_scores * norm_align.unsqueeze(-1)
        return target_labels, target_bboxes, target_scores, fg_mask, target_gt_idx.long()
