"""Test-time flip: fuse a pass on the image with a pass on its mirror image.

:class:`sunkit.seg.predict.Predictor` with ``flip_tta`` segments the (second-pass) image and the
image mirrored left-right, both down to ``zoom_conf``, each run keeping the mask probabilities of
each class's best detection (:class:`sunkit.seg.result.SoftPass`). :func:`fuse_mirrored` fuses each
class's best detection with its mirror image: mask probabilities averaged over the runs that found
the class, then thresholded at the class's mask threshold. :func:`fuse_crops` does the same for one
class over crops of several sizes around one centre (``PredictConfig.edge_crop_scales``).
"""

from __future__ import annotations

import numpy as np

from sunkit.seg.result import SegResult, SoftMask, SoftResult

__all__ = ["fuse_crops", "fuse_mirrored", "place_probabilities"]


def place_probabilities(soft: dict[int, SoftMask], shape: tuple[int, int], classes: set[int]) -> dict[int, np.ndarray]:
    """Whole-image mask probabilities of each class's best detection.

    Parameters
    ----------
    soft : dict of int to SoftMask
        Best detection per class of one pass (:attr:`sunkit.seg.result.SoftPass.best`).
    shape : (int, int)
        Image size ``(H, W)``.
    classes : set of int
        The classes to keep.

    Returns
    -------
    dict of int to (H, W) float32
        The probabilities inside each box, 0 outside it.
    """
    maps = {}
    for cls, e in soft.items():
        if cls in classes:
            m = np.zeros(shape, np.float32)
            m[e.row0:e.row0 + e.prob.shape[0], e.col0:e.col0 + e.prob.shape[1]] = e.prob
            maps[cls] = m
    return maps


def fuse_mirrored(res: SegResult, soft: dict[int, SoftMask], soft_m: dict[int, SoftMask]) -> SoftResult:
    """Flip test-time augmentation: fuse each class's best detection with the mirrored run's.

    Per class found by either run, the fused detection has the mean mask probability of the runs
    that found it (mirrored back), thresholded at the class's mask threshold, the mean box of those
    runs and the mean score of both runs (0 for a miss); it replaces the class's best detection, the
    other detections of ``res`` are kept. A fused detection whose mask is empty is dropped.

    Parameters
    ----------
    res : SegResult
        Detections of the image, ``(C, H, W)`` masks.
    soft : dict of int to SoftMask
        Best detection per class of the same pass (:attr:`sunkit.seg.result.SoftPass.best`).
    soft_m : dict of int to SoftMask
        Best detection per class of the pass on the image mirrored left-right (mirrored pixels).

    Returns
    -------
    SoftResult
        The fused detections sorted by score, and the fused (H, W) float32 probabilities of every
        class found by either run.
    """
    h0, w0 = res.masks.shape[1:]
    inst, boxes, scores, classes = [], [], [], []
    maps: dict[int, np.ndarray] = {}
    for cls in sorted(set(soft) | set(soft_m)):
        acc = np.zeros((h0, w0), np.float32)
        runs, bxs, sc = 0, [], 0.0
        for entry, mirrored in ((soft.get(cls), False), (soft_m.get(cls), True)):
            if entry is None:
                continue
            box, r0, c0, prob, thr = entry.box, entry.row0, entry.col0, entry.prob, entry.threshold
            h, w = prob.shape
            if mirrored:
                prob, c0 = prob[:, ::-1], w0 - c0 - w
                box = np.array([w0 - box[2], box[1], w0 - box[0], box[3]])
            acc[r0:r0 + h, c0:c0 + w] += prob
            runs += 1
            bxs.append(box)
            sc += entry.score
        score = sc / 2.0
        mask = acc > thr * runs
        maps[cls] = acc / runs
        if mask.any():
            inst.append(mask)
            boxes.append(np.mean(bxs, axis=0))
            scores.append(score)
            classes.append(cls)
    for k in range(len(res.scores)):  # the other detections of the unmirrored run
        c = int(res.classes[k])
        if c not in soft or k != int(np.flatnonzero(res.classes == c)[0]):
            inst.append(res.instance_masks[k])
            boxes.append(res.boxes[k])
            scores.append(res.scores[k])
            classes.append(c)
    return SoftResult(_by_score(inst, boxes, scores, classes, res), maps)


def _by_score(inst: list, boxes: list, scores: list, classes: list, like: SegResult) -> SegResult:
    """Detections (masks, xyxy boxes, scores, classes) as a result sorted by score (stable), with
    ``like``'s image size, class count and merge rule."""
    h0, w0 = like.masks.shape[1:]
    if not scores:
        return SegResult.from_detections(np.zeros((0, h0, w0), bool), np.zeros((0, 4)), np.zeros(0),
                                         np.zeros(0, np.int64), like.masks.shape[0], like.merge)
    order = np.argsort(-np.asarray(scores), kind="stable")
    return SegResult.from_detections(np.stack(inst)[order], np.asarray(boxes, np.float64)[order],
                                     np.asarray(scores)[order], np.asarray(classes, np.int64)[order],
                                     like.masks.shape[0], like.merge)


def fuse_crops(softs: list[SoftResult], origins: list[tuple[int, int]], base: int, cls: int,
               threshold: float) -> SegResult:
    """One class's best detection fused over crops of one image that overlap (e.g. of several sizes).

    The class's mask probabilities of every crop that found it are placed in the pixels of crop
    ``base`` and averaged over those crops, then thresholded at ``threshold``; the fused detection has the
    mean box of those crops and the mean score over every crop (0 for a miss), and replaces the
    class's best detection of crop ``base``, whose other detections are kept. As
    :func:`fuse_mirrored` does for an image and its mirror image.

    Parameters
    ----------
    softs : list of SoftResult
        Each crop's detections and per-class probabilities (over the crop, 0 outside the box), in
        that crop's pixels.
    origins : list of (int, int)
        Each crop's top-left pixel ``(x0, y0)`` in the image
        (:func:`sunkit.seg.letterbox.crop_square`).
    base : int
        The crop whose pixels the result is in.
    cls : int
        The class fused.
    threshold : float
        The class's mask probability threshold.

    Returns
    -------
    SegResult
        In crop ``base``'s pixels, sorted by score, not yet cut at any confidence.
    """
    ref = softs[base].result
    h0, w0 = ref.masks.shape[1:]
    bx, by = origins[base]
    acc = np.zeros((h0, w0), np.float32)
    boxes, score, runs = [], 0.0, 0
    for soft, (x0, y0) in zip(softs, origins, strict=True):
        prob = soft.probs.get(cls)
        hits = np.flatnonzero(soft.result.classes == cls)
        if prob is None or not len(hits):
            continue
        dx, dy = x0 - bx, y0 - by
        h, w = prob.shape
        r0, r1, c0, c1 = max(dy, 0), min(dy + h, h0), max(dx, 0), min(dx + w, w0)
        if r1 > r0 and c1 > c0:
            acc[r0:r1, c0:c1] += prob[r0 - dy:r1 - dy, c0 - dx:c1 - dx]
        runs += 1
        boxes.append(soft.result.boxes[hits[0]] + np.array([dx, dy, dx, dy], np.float64))
        score += float(soft.result.scores[hits[0]])
    keep = np.ones(len(ref.scores), bool)
    hits = np.flatnonzero(ref.classes == cls)
    if len(hits):
        keep[hits[0]] = False
    inst, bxs = list(ref.instance_masks[keep]), list(ref.boxes[keep])
    scs, labels = list(ref.scores[keep]), list(ref.classes[keep])
    mask = acc > threshold * runs if runs else np.zeros((h0, w0), bool)
    if mask.any():
        inst.append(mask)
        bxs.append(np.mean(boxes, axis=0))
        scs.append(score / len(softs))
        labels.append(cls)
    return _by_score(inst, bxs, scs, labels, ref)
