"""Every setting of a segmentation predictor, in one frozen dataclass with the deployed defaults.

:class:`PredictConfig` is the one place the predictor's defaults live: ``sunkit segment``,
``sunkit measure --masks model``, :func:`sunkit.seg.predict.load_predictor` and the batch runners
build or take one, and its :meth:`~PredictConfig.to_dict` is written whole into the provenance of
their outputs. It imports without torch.
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass

import numpy as np

from sunkit.errors import ValidationError

__all__ = ["BACKENDS", "EDGE_CROP_FUSIONS", "MERGE_MODES", "PredictConfig"]

MERGE_MODES = ("best", "union")
#: Inference backends of the predictor (:attr:`PredictConfig.backend`).
BACKENDS = ("torch", "onnx")
#: How the head to measure is chosen among several (:attr:`PredictConfig.target`).
TARGETS = ("top", "central")
#: How the edge model's crops are combined (:attr:`PredictConfig.edge_crop_fusion`).
EDGE_CROP_FUSIONS = ("probabilities", "median")


@dataclass(frozen=True)
class PredictConfig:
    """Every setting of a :class:`Predictor`, with the deployed defaults.

    Attributes
    ----------
    imgsz : int or None
        Letterbox size in pixels (multiple of 32). None: the training image size stored in the weights
        (:func:`~sunkit.seg.predict.load_predictor`), else 640.
    conf : float
        Detection confidence threshold.
    iou : float
        NMS IoU threshold.
    max_det : int
        Maximum detections per image.
    classes : tuple of int or None
        Dataset class of each model output class (e.g. ``(1,)`` for an edge-only model). None: the
        mapping stored in the weights (:func:`~sunkit.seg.predict.load_predictor`), else ``0 .. nc-1``.
    num_classes : int
        Number of dataset classes in :attr:`SegResult.masks` (2).
    merge : {"best", "union"}
        How the per-class masks are made (module docstring).
    auto : bool
        Minimal (stride-multiple) letterbox padding instead of a square canvas.
    refine_classes : tuple of int
        Experimental: dataset classes whose mask probabilities are refined with a colour guided filter
        on the original image before thresholding (:func:`sunkit.seg.masks.guided_filter`); default
        none. With ground-truth prototypes at 320 px it raised the disc-surface IoU (front 0.956 ->
        0.975) and lowered the disc-edge IoU (side 0.498 -> 0.487): ``(0,)`` is the only candidate.
    refine_radius_px : int or None
        Guided-filter radius; None: half a prototype cell in original pixels.
    refine_eps : float
        Guided-filter regularisation.
    zoom : bool or None
        Two-pass prediction (module docstring), for weights trained with zoom crops. None: as the
        weights were trained (``zoom > 0`` in their training config, :func:`load_predictor`), else off.
    zoom_margin : float
        Side of the second-pass crop as a multiple of the head box's long side (>= 1).
    zoom_conf : float
        Confidence threshold of the first pass when it only places the crop (``conf`` if lower). A
        small or distant head, or a side view showing little disc, is often found only weakly in the
        whole image and then confidently in the magnified crop; the detections returned still pass
        ``conf``.
    flip_tta : bool
        Test-time flip (:func:`sunkit.seg.tta.fuse_mirrored`): the (second-pass) image is also segmented
        mirrored left-right, both runs down to ``zoom_conf``; the fused detections returned pass
        ``conf``. On by default: with :attr:`mask_threshold` it lowered the end-to-end thickness MAPE on
        held-out scenes (never the ``benchmark`` card), e.g. from 21.9 % to 16.8 %
        (``benchmarks/segmentation.md``).
    mask_threshold : tuple of float
        Mask probability threshold per dataset class (0.5 = logit 0, the reference); a single value
        (a float or a one-element sequence) is used for every class. Default ``(0.5, 0.6)``: the
        edge's is raised because the rim thickness is the extent of the edge mask, and a mask that
        spills onto petals or the back of the head widens it.
    refiner : str or None
        Second-stage disc-edge refiner (:mod:`sunkit.seg.refine`) that
        :func:`~sunkit.seg.predict.load_predictor` loads:
        ``"auto"`` (:data:`sunkit.seg.weights.DEFAULT_REFINER` when that file exists and was trained
        on the weights), a refiner file, or None. In :attr:`Predictor.config` it records the refiner
        in use: its file, ``"in memory"``, or None.
    edge_weights : str or None
        Single-task disc-edge model (one class, trained on side-view zoom crops, the paper's
        independent edge task) that segments the zoom crop in place of the main model's disc edge,
        in every view but a front view (:meth:`~sunkit.seg.predict.Predictor.predict`): ``"auto"``
        (:data:`sunkit.seg.weights.DEFAULT_EDGE_WEIGHTS` when that file exists), a weights file, or
        None (the main model's own edge). It runs with this config's ``flip_tta`` and edge
        ``mask_threshold``. In :attr:`Predictor.config` it records the model in use.
    edge_crop_scales : tuple of float
        The crops the edge model segments, as multiples of the zoom crop's side around its centre
        (1.0, the zoom crop itself, always among them), each flip-fused as one crop is (see
        ``edge_crop_flip``); by default (``edge_crop_fusion``) the edge probabilities of the crops
        that find the band are averaged in image pixels and thresholded at the edge threshold,
        with the mean box and the mean score over every crop (:func:`sunkit.seg.tta.fuse_crops`).
        ``(1.0,)``: the zoom crop alone. Where a band's outline falls moves with the crop ("How
        much of the thickness error is where the crop falls", ``benchmarks/segmentation.md``);
        each further crop costs one or two edge forwards.
    edge_crop_fusion : {"probabilities", "median"}
        With several ``edge_crop_scales``: fuse the crops' edge probabilities (above), or keep
        each further crop's disc edge apart (:meth:`~sunkit.seg.predict.Predictor.predict`
        ``variants``) so that where sunkit measures captures the side view is measured once per
        crop and keeps the measurement of the median thickness (:mod:`sunkit.batch.edge_crops`).
    edge_crop_flip : bool
        The further crops (scale not 1) are flip-fused as the zoom crop is (with ``flip_tta``);
        False: one unmirrored pass each, one edge forward per further crop instead of two.
    zoom_margin_variants : tuple of float
        Further zoom margins (each >= 1, not ``zoom_margin``): where sunkit measures captures, a side
        view is also segmented on the zoom crop of each, around the same head box (the main model's
        zoom pass and the edge model, as on the zoom crop), measured once per crop, and keeps the
        measurement of the median thickness (:mod:`sunkit.batch.edge_crops`, flag
        ``zoom_crops_median``). Empty (the default): the zoom crop alone. Each margin costs a zoom
        pass and an edge pass (``benchmarks/segmentation.md``, "the median thickness of three zoom
        crops"); not with several ``edge_crop_scales``.
    edge_with_main : bool
        With an edge model, average its best band's mask probabilities with the main model's own
        best disc-edge detection on the zoom crop (both flip-fused; no further forward) and threshold
        at the edge threshold, in every view but a front view (``benchmarks/segmentation.md``, "The
        edge model and the main model's own edge, averaged"). Off: the edge model's band alone.
        Not with several ``edge_crop_scales``.
    backend : {"torch", "onnx"}
        What runs the model's forward: torch eager (the training and reference path), or ONNX
        Runtime on the CPU (:mod:`sunkit.seg.onnx_backend`: the weights exported once, cached by
        their SHA-256; about twice as fast). Everything around the forward is the same code.
    target : {"top", "central"}
        Which head a capture measures when the first pass sees several: the head nearest the optical
        axis and the camera, of plausible 3-D size, with the disc edge nearest it in 3-D
        (``central``, the default; :mod:`sunkit.seg.target`), or the top-scoring detection (``top``).
        ``central`` needs the capture's depth, so it applies where sunkit measures captures
        (:func:`sunkit.batch.capture.measure_capture`); :meth:`Predictor.predict` alone zooms on
        the top detection. Chosen on field and default tuning sets (``benchmarks/field.md``).
    centre_look : bool
        With the ``central`` target (where sunkit measures captures), the first pass also runs on a
        square crop of half the image's long side around its centre, at twice the first pass's
        scale, and its detections join the candidate heads: a small or distant target that the
        whole image shows too coarsely (a capture is aimed at its plant). One more forward per
        capture that takes it (``benchmarks/field.md``, "A second look at the middle of the image";
        :func:`sunkit.seg.target.choose_target`).
    centre_look_deg : float
        The centre look is taken only when the whole image gives no target within this angle of
        the optical axis (degrees; 0 = every capture).
    join_same_head : bool
        With the ``central`` target, the zoom crop spans the target's own first-pass detections
        (``sunkit.seg.target.HeadChoice.zoom_box``) rather than its box joined with the best
        detection of each other class that meets it (``SegResult.head_box``, which can be a
        neighbour's).
    rechoose_ambiguous : bool
        Where sunkit measures a plant's views (:func:`sunkit.batch.run_measure`): a front view whose
        target was a close call (``target_ambiguous``) and whose diameter disagrees with the side
        view's is measured again on the runner-up head, which replaces it (flag
        ``target_rechosen``) when the two views then agree (:mod:`sunkit.batch.rechoose`). A
        plant-level step: it does not change how one capture is segmented. On by default, chosen on
        a field and two default tuning sets (``benchmarks/field.md``, "The runner-up of an
        ambiguous front").
    rechoose_ambiguous_side : bool
        The same for side views: a side view whose target was a close call and whose diameter
        disagrees with the front's is measured again on the runner-up head, which replaces it when
        it then agrees with the front (flag ``target_rechosen``); after the fronts' step. Off by
        default (``benchmarks/field.md``, "The runner-up of an ambiguous side view").
    resolve_indistinct : bool
        Where sunkit measures a plant's views: a view that failed because its target could not be told
        apart from another head (a close call) is measured on each of the two heads, and the one that
        alone agrees with the plant's other view replaces the failure (flags ``target_ambiguous`` and
        ``target_by_other_view``; :func:`sunkit.batch.rechoose.resolve_indistinct`). A plant-level
        step, before ``rechoose_ambiguous``. On by default, chosen on four field and four default
        tuning sets (``benchmarks/field.md``, "A close call that the plant's other view settles").
    """

    imgsz: int | None = None
    conf: float = 0.25
    iou: float = 0.7
    max_det: int = 300
    classes: tuple[int, ...] | None = None
    num_classes: int = 2
    merge: str = "best"
    auto: bool = True
    refine_classes: tuple[int, ...] = ()
    refine_radius_px: int | None = None
    refine_eps: float = 1e-3
    zoom: bool | None = None
    zoom_margin: float = 1.4
    zoom_conf: float = 0.05
    flip_tta: bool = True
    mask_threshold: tuple[float, ...] = (0.5, 0.6)
    refiner: str | None = "auto"
    edge_weights: str | None = "auto"
    edge_crop_scales: tuple[float, ...] = (1.0,)
    edge_crop_fusion: str = "probabilities"
    edge_crop_flip: bool = True
    zoom_margin_variants: tuple[float, ...] = ()
    edge_with_main: bool = False
    backend: str = "onnx"
    target: str = "central"
    centre_look: bool = True
    centre_look_deg: float = 0.0
    join_same_head: bool = True
    rechoose_ambiguous: bool = True
    rechoose_ambiguous_side: bool = False
    resolve_indistinct: bool = True

    def __post_init__(self) -> None:
        def put(name: str, value) -> None:  # normalise a field of the frozen instance
            object.__setattr__(self, name, value)
        if self.backend not in BACKENDS:
            raise ValidationError(f"backend: expected one of {', '.join(BACKENDS)}, got {self.backend!r}")
        if self.target not in TARGETS:
            raise ValidationError(f"target: expected one of {', '.join(TARGETS)}, got {self.target!r}")
        if self.merge not in MERGE_MODES:
            raise ValidationError(f"merge: expected one of {', '.join(MERGE_MODES)}, got {self.merge!r}")
        imgsz = self.imgsz
        if imgsz is not None:
            if int(imgsz) != imgsz or imgsz < 32 or imgsz % 32:
                raise ValidationError(f"imgsz: expected a positive multiple of 32, got {imgsz!r}")
            put("imgsz", int(imgsz))
        if not 0.0 <= self.conf <= 1.0:
            raise ValidationError(f"conf: expected a value in [0, 1], got {self.conf!r}")
        put("conf", float(self.conf))
        put("iou", float(self.iou))
        put("max_det", int(self.max_det))
        put("classes", None if self.classes is None else tuple(int(c) for c in self.classes))
        put("num_classes", int(self.num_classes))
        put("auto", bool(self.auto))
        put("refine_classes", tuple(int(c) for c in self.refine_classes))
        put("refine_eps", float(self.refine_eps))
        if not self.zoom_margin >= 1.0:
            raise ValidationError(f"zoom_margin: expected a number >= 1, got {self.zoom_margin!r}")
        if not 0.0 <= self.zoom_conf <= 1.0:
            raise ValidationError(f"zoom_conf: expected a value in [0, 1], got {self.zoom_conf!r}")
        put("zoom", None if self.zoom is None else bool(self.zoom))
        put("zoom_margin", float(self.zoom_margin))
        put("zoom_conf", float(self.zoom_conf))
        put("flip_tta", bool(self.flip_tta))
        put("centre_look", bool(self.centre_look))
        if not 0.0 <= self.centre_look_deg <= 90.0:
            raise ValidationError(f"centre_look_deg: expected a value in [0, 90], got {self.centre_look_deg!r}")
        put("centre_look_deg", float(self.centre_look_deg))
        put("join_same_head", bool(self.join_same_head))
        put("rechoose_ambiguous", bool(self.rechoose_ambiguous))
        put("rechoose_ambiguous_side", bool(self.rechoose_ambiguous_side))
        put("resolve_indistinct", bool(self.resolve_indistinct))
        thr = np.asarray(self.mask_threshold, dtype=np.float64)
        if thr.ndim == 0 or thr.shape == (1,):  # one threshold for every class
            thr = np.full(self.num_classes, thr.reshape(-1)[0])
        if thr.shape != (self.num_classes,) or not ((thr > 0) & (thr < 1)).all():
            raise ValidationError(
                f"mask_threshold: expected one probability in (0, 1) or one per class ({self.num_classes}), "
                f"got {self.mask_threshold!r}")
        put("mask_threshold", tuple(float(t) for t in thr))
        if self.refiner is not None:
            put("refiner", os.fspath(self.refiner))
        if self.edge_weights is not None:
            put("edge_weights", os.fspath(self.edge_weights))
        scales = tuple(sorted({float(v) for v in np.atleast_1d(self.edge_crop_scales)}))
        if 1.0 not in scales or not all(0.5 <= v <= 2.0 for v in scales):
            raise ValidationError("edge_crop_scales: expected multiples of the zoom crop's side in [0.5, 2] "
                                  f"with 1.0 among them, got {self.edge_crop_scales!r}")
        put("edge_crop_scales", scales)
        if self.edge_crop_fusion not in EDGE_CROP_FUSIONS:
            raise ValidationError(f"edge_crop_fusion: expected one of {', '.join(EDGE_CROP_FUSIONS)}, "
                                  f"got {self.edge_crop_fusion!r}")
        put("edge_crop_flip", bool(self.edge_crop_flip))
        margins = tuple(sorted({float(v) for v in np.atleast_1d(self.zoom_margin_variants)}))
        if not all(v >= 1.0 and v != self.zoom_margin for v in margins):
            raise ValidationError("zoom_margin_variants: expected zoom margins >= 1 other than zoom_margin "
                                  f"({self.zoom_margin:g}), got {self.zoom_margin_variants!r}")
        if margins and len(scales) > 1:
            raise ValidationError("zoom_margin_variants: not with several edge_crop_scales (one or the other)")
        put("zoom_margin_variants", margins)
        put("edge_with_main", bool(self.edge_with_main))
        if self.edge_with_main and len(scales) > 1:
            raise ValidationError("edge_with_main: not with several edge_crop_scales (one or the other)")

    def replace(self, **changes) -> PredictConfig:
        """A copy with ``changes`` applied (validated again)."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        """Every field, JSON-ready (tuples as lists): the record written into provenance."""
        out = dataclasses.asdict(self)
        for k, v in out.items():
            if isinstance(v, tuple):
                out[k] = list(v)
        return out
