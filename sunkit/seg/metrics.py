"""Detection and segmentation metrics as the reference validator computes them.

Per image, predictions are matched to ground truth greedily and independently at each IoU threshold
in ``IOU_THRESHOLDS`` (:func:`match_predictions`); over the whole set, :func:`ap_per_class` sorts all
predictions by confidence and computes per-class AP (101-point interpolation of the precision
envelope, integrated with the trapezoidal rule) and P / R at the single confidence maximising the
class-mean F1 (smoothed with a 101-tap box filter).  :class:`MetricAccumulator` collects the per-image
statistics for boxes and masks and produces the reported numbers.

Everything here is numpy; torch tensors are accepted and converted.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from sunkit.errors import ValidationError

__all__ = [
    "IOU_THRESHOLDS",
    "box_iou",
    "mask_iou",
    "match_predictions",
    "compute_ap",
    "smooth",
    "ap_per_class",
    "ClassMetrics",
    "MetricAccumulator",
]

#: IoU thresholds 0.50, 0.55, ..., 0.95.
IOU_THRESHOLDS = np.linspace(0.5, 0.95, 10)


def _np(a, dtype=None) -> np.ndarray:
    if hasattr(a, "detach"):
        a = a.detach().cpu().numpy()
    return np.asarray(a, dtype=dtype)


def box_iou(box1, box2, *, eps: float = 1e-7) -> np.ndarray:
    """IoU matrix ``inter / (area1 + area2 - inter + eps)`` of xyxy boxes.

    Parameters
    ----------
    box1 : (N, 4) float, xyxy pixels (ground truth)
    box2 : (M, 4) float, xyxy pixels (predictions)

    Returns
    -------
    (N, M) float64
    """
    b1 = _np(box1, np.float64).reshape(-1, 4)
    b2 = _np(box2, np.float64).reshape(-1, 4)
    lt = np.maximum(b1[:, None, :2], b2[None, :, :2])
    rb = np.minimum(b1[:, None, 2:], b2[None, :, 2:])
    wh = np.clip(rb - lt, 0, None)
    inter = wh[..., 0] * wh[..., 1]
    a1 = np.prod(np.clip(b1[:, 2:] - b1[:, :2], 0, None), 1)
    a2 = np.prod(np.clip(b2[:, 2:] - b2[:, :2], 0, None), 1)
    return inter / (a1[:, None] + a2[None, :] - inter + eps)


def mask_iou(gt_masks, pred_masks, *, eps: float = 1e-7) -> np.ndarray:
    """IoU matrix ``G·Pᵀ / (|G| + |P| - G·Pᵀ + eps)`` of binary masks.

    Parameters
    ----------
    gt_masks : (N, H, W) or (N, H*W) bool
    pred_masks : (M, H, W) or (M, H*W) bool, same pixel grid

    Returns
    -------
    (N, M) float64
    """
    g = _np(gt_masks)
    p = _np(pred_masks)
    g = g.reshape(g.shape[0], -1).astype(np.float32)
    p = p.reshape(p.shape[0], -1).astype(np.float32)
    if g.shape[0] and p.shape[0] and g.shape[1] != p.shape[1]:
        raise ValidationError(f"mask_iou: masks must share a grid, got {g.shape[1]} and {p.shape[1]} pixels")
    inter = (g @ p.T).astype(np.float64)
    union = g.sum(1)[:, None] + p.sum(1)[None, :] - inter
    return inter / (union + eps)


def match_predictions(pred_classes, true_classes, iou, *, thresholds=IOU_THRESHOLDS) -> np.ndarray:
    """Greedy matching of predictions to ground truth, independently at each IoU threshold.

    At threshold t: collect the (gt, pred) pairs with IoU >= t and equal class, sort by IoU
    descending, keep each prediction's first pair, then each GT's first pair (after re-ordering by
    prediction index, i.e. the highest-confidence prediction when predictions are sorted by
    confidence). Those predictions are true positives at t.

    Parameters
    ----------
    pred_classes : (M,) int
    true_classes : (N,) int
    iou : (N, M) float
        IoU of every GT with every prediction.
    thresholds : (T,) float

    Returns
    -------
    (M, T) bool
        True-positive flags.
    """
    pc = _np(pred_classes).reshape(-1)
    tc = _np(true_classes).reshape(-1)
    thresholds = np.asarray(thresholds, dtype=np.float64)
    correct = np.zeros((pc.shape[0], thresholds.shape[0]), dtype=bool)
    if pc.shape[0] == 0 or tc.shape[0] == 0:
        return correct
    iou = _np(iou, np.float64).reshape(tc.shape[0], pc.shape[0])
    iou = iou * (tc[:, None] == pc[None, :])
    for k, t in enumerate(thresholds):
        matches = np.stack(np.nonzero(iou >= t), 1)  # [n, 2] (gt, pred)
        if matches.shape[0] == 0:
            continue
        if matches.shape[0] > 1:
            order = np.argsort(iou[matches[:, 0], matches[:, 1]], kind="stable")[::-1]
            matches = matches[order]
            matches = matches[np.unique(matches[:, 1], return_index=True)[1]]
            matches = matches[np.unique(matches[:, 0], return_index=True)[1]]
        correct[matches[:, 1], k] = True
    return correct


def compute_ap(recall: np.ndarray, precision: np.ndarray) -> float:
    """AP from a recall / precision curve: sentinels, monotone envelope, 101-point interp, trapezoid.

    Parameters
    ----------
    recall, precision : (n,) float
        Cumulative curves over predictions sorted by descending confidence.

    Returns
    -------
    float
    """
    mrec = np.concatenate(([0.0], np.asarray(recall, dtype=np.float64), [1.0]))
    mpre = np.concatenate(([1.0], np.asarray(precision, dtype=np.float64), [0.0]))
    mpre = np.flip(np.maximum.accumulate(np.flip(mpre)))
    x = np.linspace(0, 1, 101)
    return float(np.trapezoid(np.interp(x, mrec, mpre), x))


def smooth(y: np.ndarray, f: float = 0.1) -> np.ndarray:
    """Box-filter smoothing with edge padding: ``round(2*f*len(y)) // 2 + 1`` taps (101 for 1000 points, f=0.1)."""
    y = np.asarray(y, dtype=np.float64)
    nf = round(len(y) * f * 2) // 2 + 1
    p = np.ones(nf // 2)
    yp = np.concatenate((p * y[0], y, p * y[-1]), 0)
    return np.convolve(yp, np.ones(nf) / nf, mode="valid")


@dataclass(frozen=True)
class ClassMetrics:
    """Per-class results of :func:`ap_per_class`.

    Attributes
    ----------
    classes : (C,) int
        Classes with at least one GT instance, ascending.
    p, r, f1 : (C,) float
        Precision, recall and F1 at IoU 0.5, at the confidence maximising the class-mean F1.
    ap : (C, T) float
        AP per class and IoU threshold.
    n_gt, n_pred : (C,) int
        GT instances and predictions per class.
    conf_threshold : float
        The confidence at which P and R are read.
    """

    classes: np.ndarray
    p: np.ndarray
    r: np.ndarray
    f1: np.ndarray
    ap: np.ndarray
    n_gt: np.ndarray
    n_pred: np.ndarray
    conf_threshold: float

    @property
    def mp(self) -> float:
        """Mean precision over classes (0 when no class has GT)."""
        return float(self.p.mean()) if len(self.p) else 0.0

    @property
    def mr(self) -> float:
        """Mean recall over classes (0 when no class has GT)."""
        return float(self.r.mean()) if len(self.r) else 0.0

    @property
    def map50(self) -> float:
        """Mean AP at IoU 0.5 (0 when no class has GT)."""
        return float(self.ap[:, 0].mean()) if len(self.ap) else 0.0

    @property
    def map(self) -> float:
        """Mean AP over classes and the IoU thresholds 0.50:0.95 (0 when no class has GT)."""
        return float(self.ap.mean()) if len(self.ap) else 0.0

    def to_dict(self) -> dict:
        """Summary row: ``P, R, map50, map``."""
        return {"P": self.mp, "R": self.mr, "map50": self.map50, "map": self.map}


def ap_per_class(tp, conf, pred_cls, target_cls, *, eps: float = 1e-16) -> ClassMetrics:
    """Per-class AP, P and R over a whole set (the reference's ``ap_per_class``).

    Parameters
    ----------
    tp : (P, T) bool
        True-positive flags per prediction and IoU threshold.
    conf : (P,) float
        Prediction confidences.
    pred_cls : (P,) int
        Predicted classes.
    target_cls : (G,) int
        Classes of all GT instances.

    Returns
    -------
    ClassMetrics
        Classes without GT are ignored; classes with GT but no prediction get AP = P = R = 0.
    """
    tp = _np(tp, bool)
    conf = _np(conf, np.float64).reshape(-1)
    pred_cls = _np(pred_cls).reshape(-1)
    target_cls = _np(target_cls).reshape(-1)
    if tp.ndim == 1:
        tp = tp[:, None]
    if not (tp.shape[0] == conf.shape[0] == pred_cls.shape[0]):
        raise ValidationError(
            f"ap_per_class: tp, conf and pred_cls must have equal length, got {tp.shape[0]}, {conf.shape[0]}, {pred_cls.shape[0]}"
        )
    order = np.argsort(-conf, kind="stable")
    tp, conf, pred_cls = tp[order], conf[order], pred_cls[order]
    classes, n_gt = np.unique(target_cls, return_counts=True)
    nc, nt = classes.shape[0], tp.shape[1]
    x = np.linspace(0, 1, 1000)
    ap = np.zeros((nc, nt))
    p_curve = np.zeros((nc, 1000))
    r_curve = np.zeros((nc, 1000))
    n_pred = np.zeros(nc, dtype=int)
    for ci, c in enumerate(classes):
        sel = pred_cls == c
        n_pred[ci] = int(sel.sum())
        if n_pred[ci] == 0:
            continue
        tpc = tp[sel].cumsum(0)
        fpc = (1 - tp[sel]).cumsum(0)
        recall = tpc / (n_gt[ci] + eps)
        precision = tpc / (tpc + fpc)
        r_curve[ci] = np.interp(-x, -conf[sel], recall[:, 0], left=0)
        p_curve[ci] = np.interp(-x, -conf[sel], precision[:, 0], left=1)
        for j in range(nt):
            ap[ci, j] = compute_ap(recall[:, j], precision[:, j])
    f1_curve = 2 * p_curve * r_curve / (p_curve + r_curve + eps)
    if nc:
        i = int(smooth(f1_curve.mean(0), 0.1).argmax())
    else:
        i = 0
    return ClassMetrics(
        classes=classes.astype(int),
        p=p_curve[:, i],
        r=r_curve[:, i],
        f1=f1_curve[:, i],
        ap=ap,
        n_gt=n_gt.astype(int),
        n_pred=n_pred,
        conf_threshold=float(x[i]),
    )


@dataclass
class MetricAccumulator:
    """Collects per-image box and mask statistics; :meth:`compute` gives the set-level metrics.

    Parameters
    ----------
    names : dict[int, str]
        Class index -> name for the per-class entries (classes are the *dataset* class ids).
    """

    names: dict[int, str] = field(default_factory=lambda: {0: "disc_surface", 1: "disc_edge"})
    _tp_box: list = field(default_factory=list, repr=False)
    _tp_mask: list = field(default_factory=list, repr=False)
    _conf: list = field(default_factory=list, repr=False)
    _pred_cls: list = field(default_factory=list, repr=False)
    _target_cls: list = field(default_factory=list, repr=False)
    n_images: int = 0

    def update(self, *, pred_boxes, pred_conf, pred_cls, pred_masks, gt_boxes, gt_cls, gt_masks) -> None:
        """Add one image.

        Parameters
        ----------
        pred_boxes : (M, 4) float, xyxy
        pred_conf : (M,) float
        pred_cls : (M,) int
        pred_masks : (M, h, w) bool, or None to skip mask metrics
        gt_boxes : (N, 4) float, xyxy in the same pixel frame as ``pred_boxes``
        gt_cls : (N,) int
        gt_masks : (N, h, w) bool on the same grid as ``pred_masks``, or None
        """
        pc = _np(pred_cls).reshape(-1).astype(int)
        tc = _np(gt_cls).reshape(-1).astype(int)
        self.n_images += 1
        self._target_cls.append(tc)
        self._conf.append(_np(pred_conf, np.float64).reshape(-1))
        self._pred_cls.append(pc)
        if pc.shape[0] == 0:
            self._tp_box.append(np.zeros((0, 10), bool))
            self._tp_mask.append(np.zeros((0, 10), bool))
            return
        if tc.shape[0] == 0:
            self._tp_box.append(np.zeros((pc.shape[0], 10), bool))
            self._tp_mask.append(np.zeros((pc.shape[0], 10), bool))
            return
        self._tp_box.append(match_predictions(pc, tc, box_iou(gt_boxes, pred_boxes)))
        if pred_masks is None or gt_masks is None:
            self._tp_mask.append(np.zeros((pc.shape[0], 10), bool))
        else:
            self._tp_mask.append(match_predictions(pc, tc, mask_iou(gt_masks, pred_masks)))

    def compute(self) -> dict[str, float]:
        """Set-level metrics.

        Returns
        -------
        dict
            ``box_P, box_R, box_map50, box_map, mask_P, mask_R, mask_map50, mask_map`` (means over the
            classes with GT), ``n_images, n_instances``, and per class with GT
            ``{box,mask}_{P,R,map50,map}_<name>`` plus ``n_instances_<name>``.
        """
        cat = np.concatenate
        conf = cat(self._conf) if self._conf else np.zeros(0)
        pc = cat(self._pred_cls) if self._pred_cls else np.zeros(0, int)
        tc = cat(self._target_cls) if self._target_cls else np.zeros(0, int)
        tpb = cat(self._tp_box) if self._tp_box else np.zeros((0, 10), bool)
        tpm = cat(self._tp_mask) if self._tp_mask else np.zeros((0, 10), bool)
        out: dict[str, float] = {"n_images": float(self.n_images), "n_instances": float(tc.shape[0])}
        for kind, tp in (("box", tpb), ("mask", tpm)):
            m = ap_per_class(tp, conf, pc, tc)
            out.update({f"{kind}_P": m.mp, f"{kind}_R": m.mr, f"{kind}_map50": m.map50, f"{kind}_map": m.map})
            for ci, c in enumerate(m.classes):
                name = self.names.get(int(c), str(int(c)))
                out[f"{kind}_P_{name}"] = float(m.p[ci])
                out[f"{kind}_R_{name}"] = float(m.r[ci])
                out[f"{kind}_map50_{name}"] = float(m.ap[ci, 0])
                out[f"{kind}_map_{name}"] = float(m.ap[ci].mean())
                out[f"n_instances_{name}"] = float(m.n_gt[ci])
        return out
