"""The YOLO11-seg training loss: BCE classification, CIoU + DFL box, prototype masks.

Per batch the loss is ``[box * 7.5, mask * 7.5, cls * 0.5, dfl * 1.5]`` (the mask term uses the box
gain).  :meth:`SegmentationLoss.__call__` returns their sum multiplied by the batch size, which is
what the trainer back-propagates (per-image losses are summed, not averaged), plus the four
detached components for logging.

Targets come as a flat list over the batch: ``batch_idx`` (N,), ``cls`` (N,), ``bboxes`` (N, 4)
normalised xywh, and ``masks`` (B, H/4, W/4) integer *overlap maps* where value ``k`` marks the
``k``-th instance of that image (1-based, in the order of that image's rows in the flat list).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from sunkit.seg.assigner import TaskAlignedAssigner
from sunkit.seg.boxes import bbox_iou, xywh2xyxy, xyxy2xywh
from sunkit.seg.head import bbox2dist, dist2bbox, make_anchors

__all__ = ["SegmentationLoss", "band_profiles", "boundary_pixels", "crop_mask", "LOSS_NAMES"]

LOSS_NAMES = ("box_loss", "seg_loss", "cls_loss", "dfl_loss")


def crop_mask(masks: torch.Tensor, boxes: torch.Tensor) -> torch.Tensor:
    """Zero every pixel outside its box.

    Parameters
    ----------
    masks : (N, H, W) float
        Per-instance maps.
    boxes : (N, 4) float
        xyxy boxes in pixels of the maps; a pixel (row r, column c) is kept when
        ``x1 <= c < x2`` and ``y1 <= r < y2`` (exact float comparisons).

    Returns
    -------
    (N, H, W) float
    """
    _, h, w = masks.shape
    x1, y1, x2, y2 = boxes[:, :, None, None].unbind(1)  # each [N, 1, 1]
    cols = torch.arange(w, device=masks.device, dtype=boxes.dtype)[None, None, :]
    rows = torch.arange(h, device=masks.device, dtype=boxes.dtype)[None, :, None]
    keep = (cols >= x1) & (cols < x2) & (rows >= y1) & (rows < y2)
    return masks * keep


def boundary_pixels(masks: torch.Tensor) -> torch.Tensor:
    """The pixels on a binary mask's outline, one pixel either side of it.

    Parameters
    ----------
    masks : (N, H, W) float
        Binary (0/1) maps.

    Returns
    -------
    (N, H, W) float
        1 where a pixel's 3 x 3 neighbourhood holds both 1 and 0 (the dilation minus the erosion),
        else 0. Pixels beyond the frame are ignored: a mask that runs off the frame has no outline
        along the frame's edge.
    """
    m = masks[:, None]
    dilated = F.max_pool2d(m, 3, stride=1, padding=1)
    eroded = -F.max_pool2d(-m, 3, stride=1, padding=1)
    return (dilated - eroded)[:, 0]


def band_profiles(pred: torch.Tensor, gt: torch.Tensor, bins: int = 16) -> tuple[torch.Tensor, torch.Tensor]:
    """A band's width profile along its long axis, of a prediction and of its ground truth.

    The ground truth's long axis is its pixels' principal direction; the pixels whose projection on
    it lies within the ground truth's extent are binned into ``bins`` equal intervals, and each bin
    sums the prediction and the ground truth. For a rim band seen from the side each bin's sum is the
    band's local width (its axial extent, in pixels) times the bin's length: the profile is what the
    thickness is measured from, where a pixel loss sees only pixels.

    Parameters
    ----------
    pred : (N, H, W) float
        Predicted probabilities in [0, 1] (differentiable).
    gt : (N, H, W) float
        Binary (0/1) ground truth of the same instances.
    bins : int
        Intervals along the long axis.

    Returns
    -------
    pred_profile, gt_profile : (N, bins) float
        Per-bin sums, pixels (zeros for an empty ground truth).
    """
    n, h, w = gt.shape
    with torch.no_grad():
        ys = torch.arange(h, device=gt.device, dtype=gt.dtype)[:, None].expand(h, w)
        xs = torch.arange(w, device=gt.device, dtype=gt.dtype)[None, :].expand(h, w)
        mass = gt.sum((1, 2)).clamp(min=1.0)
        cx = (gt * xs).sum((1, 2)) / mass
        cy = (gt * ys).sum((1, 2)) / mass
        dx, dy = xs - cx[:, None, None], ys - cy[:, None, None]
        cxx, cyy, cxy = ((gt * dx * dx).sum((1, 2)), (gt * dy * dy).sum((1, 2)), (gt * dx * dy).sum((1, 2)))
        angle = 0.5 * torch.atan2(2.0 * cxy, cxx - cyy)  # the major axis
        s = dx * torch.cos(angle)[:, None, None] + dy * torch.sin(angle)[:, None, None]
        on = gt > 0
        big = torch.finfo(gt.dtype).max
        smin = torch.where(on, s, big).flatten(1).amin(1)[:, None, None]
        smax = torch.where(on, s, -big).flatten(1).amax(1)[:, None, None]
        keep = ((s >= smin) & (s <= smax)).to(gt.dtype)
        idx = ((s - smin) / (smax - smin).clamp(min=1e-6) * bins).floor().clamp(0, bins - 1).long()
        idx = torch.where(keep > 0, idx, torch.zeros_like(idx)).flatten(1)
        gt_profile = gt.new_zeros(n, bins).scatter_add_(1, idx, (gt * keep).flatten(1))
    pred_profile = pred.new_zeros(n, bins).scatter_add(1, idx, (pred * keep).flatten(1))
    return pred_profile, gt_profile


class SegmentationLoss:
    """Loss of the segmentation head.

    Parameters
    ----------
    num_classes : int
        Number of classes of the head.
    strides : sequence of int
        Strides of the three output levels (8, 16, 32).
    reg_max : int
        DFL bins per box side.
    box_gain, cls_gain, dfl_gain : float
        Loss gains; the mask loss uses ``box_gain``.
    topk, alpha, beta : float
        Task-aligned assigner settings.
    skip_empty_masks : bool
        Leave positives whose ground-truth mask is empty at prototype resolution out of the mask
        loss (off: the reference behaviour). Thin rims seen edge-on vanish at 1/4 resolution.
    mask_boundary_weight : float
        Extra weight of the mask pixels on the ground-truth boundary (the pixels whose 3 x 3
        neighbourhood at prototype resolution holds both mask and background: one pixel either side
        of the outline). 0 (the reference) is the plain box-averaged BCE; ``w > 0`` weights those
        pixels ``1 + w`` and each positive's loss becomes the weighted mean over its box, so that
        the loss keeps its scale. A rim band a few prototype pixels tall is mostly boundary: this
        is the objective closer to the band's axial extent (see :meth:`_mask_loss`).
    mask_profile_weight : float
        Weight of a width-profile term added to each positive's mask loss: the L1 distance between
        the predicted and the ground-truth band's width profiles along the ground truth's long axis
        (:func:`band_profiles`, 16 bins, inside the box), relative to the ground truth's area. 0 (the
        reference) leaves the loss as it is, bit for bit. The profile is what the rim thickness is
        measured from: a mask whose width is right in every bin scores 0 however its pixels sit.
    """

    def __init__(
        self,
        *,
        num_classes: int,
        strides,
        reg_max: int = 16,
        box_gain: float = 7.5,
        cls_gain: float = 0.5,
        dfl_gain: float = 1.5,
        topk: int = 10,
        alpha: float = 0.5,
        beta: float = 6.0,
        skip_empty_masks: bool = False,
        mask_boundary_weight: float = 0.0,
        mask_profile_weight: float = 0.0,
    ):
        self.num_classes = int(num_classes)
        self.strides = [float(s) for s in strides]
        self.reg_max = int(reg_max)
        self.box_gain, self.cls_gain, self.dfl_gain = float(box_gain), float(cls_gain), float(dfl_gain)
        self.assigner = TaskAlignedAssigner(self.num_classes, topk=topk, alpha=alpha, beta=beta)
        self.bce = nn.BCEWithLogitsLoss(reduction="none")
        self.skip_empty_masks = bool(skip_empty_masks)
        self.mask_boundary_weight = float(mask_boundary_weight)
        if not self.mask_boundary_weight >= 0.0:
            raise ValueError(f"mask_boundary_weight must be >= 0, got {mask_boundary_weight!r}")
        self.mask_profile_weight = float(mask_profile_weight)
        if not self.mask_profile_weight >= 0.0:
            raise ValueError(f"mask_profile_weight must be >= 0, got {mask_profile_weight!r}")

    @classmethod
    def from_model(cls, model: nn.Module, **kwargs) -> SegmentationLoss:
        """Build the loss for a model exposing ``num_classes`` (or ``nc``) and ``stride``."""
        nc = getattr(model, "num_classes", None)
        if nc is None:
            nc = model.nc
        stride = model.stride
        strides = stride.tolist() if isinstance(stride, torch.Tensor) else list(stride)
        return cls(num_classes=int(nc), strides=strides, **kwargs)

    # ------------------------------------------------------------------ targets
    @staticmethod
    def _pad_targets(batch_idx, cls, bboxes, bs: int, scale: torch.Tensor) -> torch.Tensor:
        """Flat targets -> (B, M, 5) ``cls, x1, y1, x2, y2`` in pixels, zero rows as padding."""
        n = batch_idx.shape[0]
        if n == 0:
            return torch.zeros(bs, 0, 5, device=scale.device)
        idx = batch_idx.to(scale.device).long()
        counts = torch.bincount(idx, minlength=bs)
        out = torch.zeros(bs, int(counts.max()), 5, device=scale.device)
        rows = torch.cat((cls.view(-1, 1).float(), bboxes.float()), 1).to(scale.device)
        for i in range(bs):
            sel = idx == i
            k = int(counts[i])
            if k:
                out[i, :k] = rows[sel]
        out[..., 1:5] = xywh2xyxy(out[..., 1:5] * scale)
        return out

    def _decode(self, anchor_points: torch.Tensor, pred_dist: torch.Tensor) -> torch.Tensor:
        """(B, A, 4*reg_max) logits -> (B, A, 4) xyxy boxes in grid units."""
        b, a, c = pred_dist.shape
        proj = torch.arange(self.reg_max, dtype=pred_dist.dtype, device=pred_dist.device)
        dist = pred_dist.view(b, a, 4, c // 4).softmax(3).matmul(proj)
        return dist2bbox(dist, anchor_points, xywh=False)

    def _dfl(self, pred_dist: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
        """Distribution focal loss: (n, 4*reg_max) logits, (n, 4) targets -> (n, 1)."""
        tl = target.long()
        tr = tl + 1
        wl = tr - target
        wr = 1 - wl
        logits = pred_dist.view(-1, self.reg_max)
        loss = F.cross_entropy(logits, tl.view(-1), reduction="none").view(tl.shape) * wl
        loss = loss + F.cross_entropy(logits, tr.view(-1), reduction="none").view(tl.shape) * wr
        return loss.mean(-1, keepdim=True)

    # ------------------------------------------------------------------ loss
    def __call__(self, preds, batch: dict) -> tuple[torch.Tensor, torch.Tensor]:
        """Compute the loss of one batch.

        Parameters
        ----------
        preds : (feats, mask_coeffs, proto)
            The model's train-mode output: a list of three (B, 4*reg_max + C, H_i, W_i) maps,
            (B, 32, A) mask coefficients and (B, 32, H/4, W/4) prototypes.
        batch : dict
            ``batch_idx`` (N,), ``cls`` (N,) or (N, 1), ``bboxes`` (N, 4) normalised xywh,
            ``masks`` (B, Hm, Wm) integer overlap maps.

        Returns
        -------
        total : () tensor
            ``sum(components) * B``, to back-propagate.
        components : (4,) tensor
            Detached ``box, seg, cls, dfl`` losses after gains (per image).
        """
        feats, pred_coeffs, proto = preds
        device = proto.device
        loss = torch.zeros(4, device=device)  # box, seg, cls, dfl
        bs = feats[0].shape[0]
        no = feats[0].shape[1]
        flat = torch.cat([f.view(bs, no, -1) for f in feats], 2).float()  # [B, no, A]
        pred_distri, pred_scores = flat.split((4 * self.reg_max, self.num_classes), 1)
        pred_distri = pred_distri.permute(0, 2, 1).contiguous()  # [B, A, 4*reg_max]
        pred_scores = pred_scores.permute(0, 2, 1).contiguous()  # [B, A, C]
        pred_coeffs = pred_coeffs.permute(0, 2, 1).contiguous().float()  # [B, A, 32]
        proto = proto.float()

        img_h = feats[0].shape[2] * self.strides[0]
        img_w = feats[0].shape[3] * self.strides[0]
        scale = torch.tensor([img_w, img_h, img_w, img_h], device=device, dtype=torch.float32)
        anchor_points, stride_tensor = make_anchors(feats, self.strides, 0.5)
        anchor_points, stride_tensor = anchor_points.float(), stride_tensor.float()

        targets = self._pad_targets(batch["batch_idx"], batch["cls"], batch["bboxes"], bs, scale)
        gt_labels, gt_bboxes = targets.split((1, 4), 2)  # [B, M, 1], [B, M, 4] pixels
        mask_gt = gt_bboxes.sum(2, keepdim=True).gt(0.0)

        pred_bboxes = self._decode(anchor_points, pred_distri)  # [B, A, 4] grid units
        _, target_bboxes, target_scores, fg_mask, target_gt_idx = self.assigner(
            pred_scores.detach().sigmoid(),
            (pred_bboxes.detach() * stride_tensor).type(gt_bboxes.dtype),
            anchor_points * stride_tensor,
            gt_labels,
            gt_bboxes,
            mask_gt,
        )
        target_scores_sum = max(target_scores.sum(), 1.0)

        loss[2] = self.bce(pred_scores, target_scores.to(pred_scores.dtype)).sum() / target_scores_sum

        if fg_mask.any():
            weight = target_scores.sum(-1)[fg_mask].unsqueeze(-1)  # [n_pos, 1]
            target_grid = target_bboxes / stride_tensor
            iou = bbox_iou(pred_bboxes[fg_mask], target_grid[fg_mask], ciou=True).unsqueeze(-1)
            loss[0] = ((1.0 - iou) * weight).sum() / target_scores_sum
            target_ltrb = bbox2dist(anchor_points, target_grid, self.reg_max)
            loss[3] = (
                self._dfl(pred_distri[fg_mask], target_ltrb[fg_mask]) * weight
            ).sum() / target_scores_sum
            loss[1] = self._mask_loss(
                batch["masks"].to(device), fg_mask, target_gt_idx, target_bboxes, proto, pred_coeffs, scale
            )
        else:
            loss[1] = loss[1] + (proto * 0).sum() + (pred_coeffs * 0).sum()

        loss[0] *= self.box_gain
        loss[1] *= self.box_gain
        loss[2] *= self.cls_gain
        loss[3] *= self.dfl_gain
        return loss.sum() * bs, loss.detach()

    def _mask_loss(
        self,
        masks: torch.Tensor,
        fg_mask: torch.Tensor,
        target_gt_idx: torch.Tensor,
        target_bboxes: torch.Tensor,
        proto: torch.Tensor,
        pred_coeffs: torch.Tensor,
        scale: torch.Tensor,
    ) -> torch.Tensor:
        """Per-positive BCE of ``coeff . proto`` against the assigned instance, inside its box.

        Each positive's pixel loss is averaged over the whole map and divided by its box's normalised
        area; the result is summed and divided by the number of positives. With
        ``mask_boundary_weight`` ``w > 0`` a positive's loss is instead the mean over its box with
        weight ``1 + w`` on the boundary pixels of its ground truth (:func:`boundary_pixels`).
        With ``mask_profile_weight`` ``λ > 0`` each positive's loss gains ``λ`` times the relative L1
        distance of its width profile (:func:`band_profiles`) to the ground truth's.
        """
        _, _, mh, mw = proto.shape
        if masks.shape[-2:] != (mh, mw):
            masks = F.interpolate(masks[:, None].float(), (mh, mw), mode="nearest")[:, 0]
        boxes_norm = target_bboxes / scale  # [B, A, 4] in [0, 1]
        area_norm = xyxy2xywh(boxes_norm)[..., 2:].prod(-1)  # [B, A]
        boxes_map = boxes_norm * torch.tensor([mw, mh, mw, mh], device=proto.device, dtype=boxes_norm.dtype)
        total = proto.new_zeros(())
        for i in range(fg_mask.shape[0]):
            fg = fg_mask[i]
            if not fg.any():
                total = total + (proto[i] * 0).sum() + (pred_coeffs[i] * 0).sum()
                continue
            inst = target_gt_idx[i][fg] + 1  # [n]
            gt = (masks[i][None] == inst.view(-1, 1, 1).to(masks.dtype)).float()  # [n, mh, mw]
            logits = torch.einsum("nk,khw->nhw", pred_coeffs[i][fg], proto[i])
            pix = F.binary_cross_entropy_with_logits(logits, gt, reduction="none")
            if self.mask_boundary_weight > 0.0:
                w = 1.0 + self.mask_boundary_weight * boundary_pixels(gt)
                inside = crop_mask(torch.ones_like(gt), boxes_map[i][fg])
                per = (pix * w * inside).sum((1, 2)) / (w * inside).sum((1, 2)).clamp(min=1.0)
            else:
                per = crop_mask(pix, boxes_map[i][fg]).mean((1, 2)) / area_norm[i][fg].clamp(min=1e-9)
            if self.mask_profile_weight > 0.0:
                prob = crop_mask(torch.sigmoid(logits), boxes_map[i][fg])
                pred_p, gt_p = band_profiles(prob, gt)
                per = per + self.mask_profile_weight * (pred_p - gt_p).abs().sum(1) / gt_p.sum(1).clamp(min=1.0)
            if self.skip_empty_masks:
                # a thin instance (a rim seen almost edge-on) can vanish from the 1/4-resolution
                # target; training its coefficients towards an empty mask teaches "predict nothing"
                per = per * (gt.flatten(1).amax(1) > 0)
            total = total + per.sum()
        return total / fg_mask.sum()
