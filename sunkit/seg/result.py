"""What segmentation inference returns: :class:`SegResult` and the small records of its passes.

Every record is a frozen dataclass with named fields, in original image pixels unless it says
otherwise (boxes ``x1, y1, x2, y2``; masks ``(N, H, W) bool``):

- :class:`SegResult`: the detections of one image and the mask of each class;
- :class:`BoxProbability`, :class:`BoxMasks`: mask probabilities inside one box, and the masks of
  every box with the probabilities of some (:func:`sunkit.seg.masks.soft_masks_in_boxes`);
- :class:`SoftMask`, :class:`SoftPass`: one pass of the model with the mask probabilities of each
  class's best detection, the input of the flip fusion (:mod:`sunkit.seg.tta`);
- :class:`SoftResult`: detections with each class's probabilities over the whole image;
- :class:`CropPrediction`: the second (zoom) pass on its crop, the edge refiner's training data;
- :class:`Refiner`: what the predictor asks of a second-stage mask refiner (:mod:`sunkit.seg.refine`).

This module needs neither torch nor a model.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from sunkit.io import CLASS_NAMES, LabelInstance, polygons_from_mask

__all__ = [
    "BoxMasks",
    "BoxProbability",
    "CropPrediction",
    "Refiner",
    "SegResult",
    "SoftMask",
    "SoftPass",
    "SoftResult",
]


@dataclass(frozen=True, eq=False)
class SegResult:
    """Segmentation of one image, in original image pixels.

    Attributes
    ----------
    masks : (C, H, W) bool
        One mask per dataset class (0 disc_surface, 1 disc_edge); see ``merge``.
    boxes : (N, 4) float64
        Detection boxes ``x1, y1, x2, y2`` in original pixels, sorted by descending score.
    scores : (N,) float64
        Detection confidences.
    classes : (N,) int64
        Dataset class of each detection.
    instance_masks : (N, H, W) bool
        Mask of each detection (logit > 0 inside its box).
    merge : {"best", "union"}
        How ``masks`` was made from the detections: the best detection per class, or their union.
    """

    masks: np.ndarray = field(repr=False)
    boxes: np.ndarray
    scores: np.ndarray
    classes: np.ndarray
    instance_masks: np.ndarray = field(repr=False)
    merge: str = "best"

    @classmethod
    def from_detections(cls, inst: np.ndarray, boxes: np.ndarray, scores: np.ndarray, classes: np.ndarray,
                        num_classes: int, merge: str) -> SegResult:
        """A result from detections sorted by score, with the per-class masks made by ``merge``.

        Parameters
        ----------
        inst : (N, H, W) bool
            Mask of each detection.
        boxes : (N, 4) float64
            Boxes ``x1, y1, x2, y2`` (px).
        scores : (N,) float64
            Confidences, descending.
        classes : (N,) int64
            Dataset class of each detection.
        num_classes : int
            Number of class masks ``C``.
        merge : {"best", "union"}
            Class mask rule: the class's first (best) detection, or the union of all of them.

        Returns
        -------
        SegResult
        """
        h0, w0 = inst.shape[1:]
        masks = np.zeros((num_classes, h0, w0), dtype=bool)
        for c in range(num_classes):
            idx = np.nonzero(classes == c)[0]
            if len(idx) == 0:
                continue
            masks[c] = inst[idx[0]] if merge == "best" else inst[idx].any(0)
        return cls(masks, boxes, scores, classes, inst, merge)

    def above(self, conf: float) -> SegResult:
        """The detections scoring above ``conf`` (class masks rebuilt from them); ``self`` when all do."""
        keep = self.scores > conf  # as NMS compares
        return self if keep.all() else self.subset(keep)

    def with_classes_from(self, other: SegResult, classes: Iterable[int]) -> SegResult:
        """This result with its detections of ``classes`` replaced by ``other``'s (same image).

        Parameters
        ----------
        other : SegResult
            A result on the same image (same ``(H, W)``), e.g. of a single-task model.
        classes : iterable of int
            Dataset classes taken from ``other``; every other class stays this result's.

        Returns
        -------
        SegResult
            Detections re-sorted by score, class masks rebuilt by this result's ``merge``.
        """
        classes = sorted({int(c) for c in classes})
        return self._merged(~np.isin(self.classes, classes), other, np.isin(other.classes, classes))

    def subset(self, keep: np.ndarray) -> SegResult:
        """The detections where ``keep`` ((N,) bool) is true, class masks rebuilt by ``merge``."""
        keep = np.asarray(keep, dtype=bool)
        return SegResult.from_detections(self.instance_masks[keep], self.boxes[keep], self.scores[keep],
                                         self.classes[keep], self.masks.shape[0], self.merge)

    def joined(self, other: SegResult) -> SegResult:
        """Every detection of this result and of ``other`` (the same image, e.g. another pass over part
        of it), re-sorted by score, class masks rebuilt by this result's ``merge``."""
        return self._merged(np.ones(len(self.scores), bool), other, np.ones(len(other.scores), bool))

    def _merged(self, keep: np.ndarray, other: SegResult, take: np.ndarray) -> SegResult:
        """This result's detections where ``keep`` and ``other``'s where ``take`` ((N,) bool each),
        re-sorted by score (stable), class masks rebuilt by this result's ``merge``."""
        scores = np.concatenate([self.scores[keep], other.scores[take]])
        order = np.argsort(-scores, kind="stable")
        inst = np.concatenate([self.instance_masks[keep], other.instance_masks[take]])[order]
        boxes = np.concatenate([self.boxes[keep], other.boxes[take]])[order]
        labels = np.concatenate([self.classes[keep], other.classes[take]])[order]
        return SegResult.from_detections(inst, boxes, scores[order], labels, self.masks.shape[0], self.merge)

    def head_box(self, *, grow: float = 0.25, index: int | None = None) -> np.ndarray | None:
        """Box of the head in a first-pass result: the top detection joined with the best detection of
        each other class whose box meets it (grown by ``grow`` of its size on each side).

        Parameters
        ----------
        grow : float
            Margin around the top box, as a fraction of its width and height, within which another
            class's best box counts as part of the head.
        index : int or None
            The head's detection instead of the top one (a target chosen among several heads,
            :func:`sunkit.seg.target.choose_head`); then another class joins with its best detection
            that meets the grown box.

        Returns
        -------
        (4,) float64 or None
            ``x1, y1, x2, y2`` in image pixels; None when there is no detection.
        """
        if len(self.scores) == 0:
            return None
        top = self.boxes[0 if index is None else int(index)].copy()
        w, h = top[2] - top[0], top[3] - top[1]
        near = top + np.array([-w, -h, w, h]) * grow

        def meets(b: np.ndarray) -> bool:
            return bool(b[0] < near[2] and b[2] > near[0] and b[1] < near[3] and b[3] > near[1])

        out = top.copy()
        for cls in np.unique(self.classes):
            members = np.flatnonzero(self.classes == cls)  # detections are sorted by score
            if index is None:
                members = members[:1]
            elif cls == self.classes[int(index)]:
                continue
            for i in members:
                b = self.boxes[int(i)]
                if meets(b):
                    out = np.array([min(out[0], b[0]), min(out[1], b[1]), max(out[2], b[2]), max(out[3], b[3])])
                    break
        return out

    def class_score(self, cls: int) -> float | None:
        """Highest confidence among the detections of ``cls``; None when the class was not found."""
        sel = self.classes == cls
        return float(self.scores[sel].max()) if sel.any() else None

    def to_label_instances(self, *, min_area_px: float = 4.0) -> list[LabelInstance]:
        """YOLO-seg instances of the class masks, with confidence.

        Each class mask of :attr:`masks` becomes one polygon per connected fragment (the contract's
        fragments-of-one-region convention, ``data_manifests/CONTRACT.md``), all carrying the class's
        best detection score, so that rasterising the written labels gives back :attr:`masks` (up to
        the polygon tracing).

        Parameters
        ----------
        min_area_px : float
            Fragments smaller than this (pixels) are dropped.

        Returns
        -------
        list of LabelInstance
            Polygons normalised to [0, 1] by the image width and height, class order.
        """
        out: list[LabelInstance] = []
        for cls in range(self.masks.shape[0]):
            score = self.class_score(cls)
            if score is None or not self.masks[cls].any():
                continue
            for poly in polygons_from_mask(self.masks[cls], min_area_px=min_area_px):
                out.append(LabelInstance(cls, poly, round(score, 5)))
        return out

    def to_dict(self) -> dict:
        """Summary row: number of detections, then per class its best score and mask area in pixels."""
        row: dict = {"n_detections": int(len(self.scores))}
        for cls in range(self.masks.shape[0]):
            name = CLASS_NAMES[cls] if cls < len(CLASS_NAMES) else str(cls)
            row[f"{name}_conf"] = self.class_score(cls)
            row[f"{name}_area_px"] = int(self.masks[cls].sum())
        return row


@dataclass(frozen=True, eq=False)
class BoxProbability:
    """Mask probabilities of one detection inside its box.

    Attributes
    ----------
    row0, col0 : int
        Image pixel of the box's top-left pixel.
    prob : (h_box, w_box) float32
        Probabilities of the box's pixels, from ``row0, col0``.
    """

    row0: int
    col0: int
    prob: np.ndarray = field(repr=False)


@dataclass(frozen=True, eq=False)
class BoxMasks:
    """Masks of every detection, and the probabilities of those asked for.

    Attributes
    ----------
    masks : (N, H, W) bool
        Mask of each detection (its probability above its threshold, inside its box).
    probs : dict of int to BoxProbability
        Probabilities of the requested detections, by detection index (empty boxes left out).
    """

    masks: np.ndarray = field(repr=False)
    probs: dict[int, BoxProbability]


@dataclass(frozen=True, eq=False)
class SoftMask:
    """The best detection of a class in one pass, with its mask probabilities.

    Attributes
    ----------
    box : (4,) float64
        ``x1, y1, x2, y2`` (px).
    score : float
        Confidence.
    row0, col0 : int
        Image pixel of the top-left pixel of ``prob``.
    prob : (h_box, w_box) float32
        Mask probabilities inside the box.
    threshold : float
        The class's mask probability threshold.
    """

    box: np.ndarray
    score: float
    row0: int
    col0: int
    prob: np.ndarray = field(repr=False)
    threshold: float


@dataclass(frozen=True, eq=False)
class SoftPass:
    """One pass of the model: its detections and each class's best detection with probabilities.

    Attributes
    ----------
    result : SegResult
    best : dict of int to SoftMask
        By dataset class; only detections whose mask is not empty, so each is its class's first
        detection in ``result``. Empty when the pass was run without probabilities.
    """

    result: SegResult
    best: dict[int, SoftMask]


@dataclass(frozen=True, eq=False)
class SoftResult:
    """Detections with the mask probabilities of each class's best detection over the whole image.

    Attributes
    ----------
    result : SegResult
    probs : dict of int to (H, W) float32
        By dataset class: probabilities of the class's best detection (0 outside its box).
    """

    result: SegResult
    probs: dict[int, np.ndarray]


@dataclass(frozen=True, eq=False)
class CropPrediction:
    """The second (zoom) pass of :class:`sunkit.seg.predict.Predictor` on its crop, before any refiner.

    Attributes
    ----------
    crop : (S, S, 3) uint8
        The square crop (``sunkit.seg.letterbox.crop_square``).
    origin : (int, int)
        Image pixel ``(x0, y0)`` of the crop's top-left corner.
    result : SegResult
        The crop's detections, in crop pixels.
    probs : dict of int to (S, S) float32
        Mask probabilities of each detected class's best detection (0 outside its box).
    """

    crop: np.ndarray
    origin: tuple[int, int]
    result: SegResult
    probs: dict[int, np.ndarray]


class Refiner(Protocol):
    """A second-stage mask refiner on the zoom crop (e.g. :class:`sunkit.seg.refine.EdgeRefiner`).

    Attributes
    ----------
    source : str or None
        The file it was loaded from; None when built in memory.
    """

    source: str | None

    def apply(self, crop: np.ndarray, result: SegResult, probs: dict[int, np.ndarray]) -> SegResult:
        """The crop's result ((S, S, 3) uint8 crop, crop pixels) with refined masks, given the model's
        (S, S) float32 mask probabilities per class."""
        ...
